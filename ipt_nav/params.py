"""ROS 2 parameter files over the :class:`ipt_nav.config.Config` schema, and the CLI options.

Reads and writes ``ros__parameters`` YAML as rcl does (node-name sections and
wildcards, YAML 1.1 booleans and numbers, later files overriding earlier ones),
finds the package's ``config/ipt_nav.yaml`` that the tools read first, and
holds the ``--params`` option, the argparse number and output-directory types
and the ``ipt_nav params`` command. Kept apart from the schema so that
the algorithm modules, which take a Config, do not import YAML or argparse.
"""

import argparse
import dataclasses
import math
import os
import re
import sys
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import yaml

from ipt_nav.config import (NODE_NAME, ROS_BUILTIN_PARAMETERS, SCHEMA, Config, ConfigError,
                            check_value, coerce_value, field_type, fields, from_dict, plain_value)
from ipt_nav.progress import print_error

PACKAGE = 'ipt_nav'


def params_from_yaml(data: Any, node_name: str = NODE_NAME) -> Dict[str, Any]:
    """Extract ``ros__parameters`` for ``/node_name`` from a parsed ROS 2 params file.

    As rclpy does for a node in the root namespace, every section whose name
    matches (``/**``, ``/*``, ``node_name`` with or without the leading slash,
    ``/**/node_name``) applies in file order, a later one overriding an earlier
    one; sections of other nodes or namespaces (``/ns/node_name``) do not apply.
    Namespaces may be nested mappings. ROS_BUILTIN_PARAMETERS must be booleans
    and are left out. Dotted nesting is not used by ipt_nav.
    """
    return _merge_sections(_applying_sections(data, node_name))


def _applying_sections(data: Any, node_name: str) -> List[Tuple[str, Dict[str, Any]]]:
    """(name, parameters) of the sections of a parsed file that apply to ``/node_name``.

    In file order, ROS_BUILTIN_PARAMETERS checked and left out.
    """
    if not isinstance(data, dict):
        raise ConfigError('parameter file must be a mapping of node names')
    sections = []
    for name, params in _node_sections(data, ''):
        if _section_applies(name, '/' + node_name):
            params = dict(params)
            for builtin in ROS_BUILTIN_PARAMETERS:
                value = params.pop(builtin, False)
                if not isinstance(value, bool):
                    raise ConfigError(f'{builtin}: expected true or false, got {value!r}')
            sections.append((name, params))
    if not sections:
        raise ConfigError(f"no '/**' or {node_name!r} section with ros__parameters")
    return sections


def _merge_sections(sections: Sequence[Tuple[str, Mapping[str, Any]]]) -> Dict[str, Any]:
    """Merge sections as rcl and rclpy do.

    One entry per section name, in the order the name first appears, with the values of its
    later occurrences; entries apply in order.
    """
    entries: Dict[str, Dict[str, Any]] = {}
    for name, params in sections:
        entries.setdefault(name, {}).update(params)
    merged: Dict[str, Any] = {}
    for params in entries.values():
        merged.update(params)
    return merged


def _node_sections(data: Mapping, namespace: str):
    """Yield (node name, ros__parameters mapping) of a params file in file order.

    An empty mapping (``ns: {}``) holds no section, as for rcl.
    """
    for key, value in data.items():
        name = f"{namespace.rstrip('/')}/{str(key).lstrip('/')}" if namespace else str(key)
        if not isinstance(value, dict):
            raise ConfigError(f'{name!r} has no ros__parameters mapping')
        if 'ros__parameters' not in value:
            yield from _node_sections(value, name)
        elif isinstance(value['ros__parameters'], dict):
            yield name, value['ros__parameters']
        else:
            raise ConfigError(f'{name!r} has no ros__parameters mapping')


def _section_applies(name: str, node_fqn: str) -> bool:
    """Whether params-file node ``name`` (``/*`` one level, ``/**`` any) matches, as rclpy.

    Raises:
        ConfigError: ``name`` has a token other than letters, digits and ``_`` or a
            wildcard (rcl refuses such a file).
    """
    tokens = name.strip('/').split('/')
    if not all(re.fullmatch(r'\w+|\*\*?', t, re.ASCII) for t in tokens):
        raise ConfigError(f'{name!r} is not a node name: its parts must be letters, digits '
                          "and '_', or the wildcards * and **")
    pattern = ''.join(r'(/\w+)*' if t == '**' else r'(/\w+)' if t == '*' else '/' + t
                      for t in tokens)
    return re.fullmatch(pattern, node_fqn, re.ASCII) is not None


class _RclLoader(yaml.SafeLoader):
    """Types unquoted scalars as the rcl parameter-file parser does (quoted ones are strings).

    Booleans: y, yes, true, on, n, no, false, off (lower, Capitalised or UPPER);
    integers: decimal, 0x hexadecimal, 0 octal (C strtol); floats: decimal with an
    optional exponent (1e-1 too), inf, nan, .inf, .nan (C strtod); anything else
    is a string (no null, timestamps or 1_000).
    """

    yaml_implicit_resolvers: Dict = {}


_RCL_WORDS = [w for base in ('y', 'yes', 'true', 'on', 'n', 'no', 'false', 'off')
              for w in (base, base.capitalize(), base.upper())]
_RclLoader.add_implicit_resolver(
    'tag:yaml.org,2002:bool', re.compile('^(?:' + '|'.join(_RCL_WORDS) + ')$'), None)
_RclLoader.add_implicit_resolver(
    'tag:yaml.org,2002:int', re.compile(r'^[-+]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)$'),
    None)
_RclLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float', re.compile(
        r'^(?:[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?'
        r'|(?i:[-+]?(?:inf|infinity|nan))|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$'), None)


def _rcl_bool(loader, node) -> bool:
    return loader.construct_scalar(node).lower() in ('y', 'yes', 'true', 'on')


def _rcl_int(loader, node) -> int:
    text = loader.construct_scalar(node)
    digits = text.lstrip('+-')
    return int(text, 16 if digits[:2] in ('0x', '0X') else 8 if digits[:1] == '0' else 10)


def _rcl_float(loader, node) -> float:
    return float(re.sub(r'^([-+]?)\.(?=[a-zA-Z])', r'\1', loader.construct_scalar(node)))


_RclLoader.add_constructor('tag:yaml.org,2002:bool', _rcl_bool)
_RclLoader.add_constructor('tag:yaml.org,2002:int', _rcl_int)
_RclLoader.add_constructor('tag:yaml.org,2002:float', _rcl_float)


def load_params_file(path: str, base: Optional[Config] = None,
                     node_name: str = NODE_NAME) -> Config:
    """Load a ROS 2 parameter YAML file over ``base`` (or the defaults), read as rclpy does.

    Raises:
        ConfigError: unreadable file, wrong layout, or a bad key (named).
    """
    return load_params_files([path], base, node_name)


def load_params_files(paths: Sequence[str], base: Optional[Config] = None,
                      node_name: str = NODE_NAME) -> Config:
    """Load ROS 2 parameter files over ``base`` (or the defaults) as the node takes them.

    As with repeated ``--params-file``, a later file overrides an earlier one
    section name by section name: rcl keeps one entry per name, in the order the
    name first appears in any file, so after a ``/**`` section in an earlier file
    a ``/ipt_nav_node`` section beats the ``/**`` sections of later ones. Each
    value must have the type rcl gives it (a double is written with a decimal
    point, an array of doubles has nothing else), and the cross-field rules
    apply to the merged result only. ``node_name`` may start with the node's
    namespace (``robot1/ipt_nav_node``).

    Raises:
        ConfigError: unreadable file, wrong layout, or a bad key (named with its file).
    """
    sections: List[Tuple[str, Dict[str, Any]]] = []
    for path in paths:
        sections += _read_params_file(str(path), node_name)
    try:
        return from_dict(_merge_sections(sections), base)
    except ConfigError as exc:                  # only a cross-field rule is left
        raise ConfigError(f'{", ".join(map(str, paths))}: {exc}') from None


def check_params_files(paths: Sequence[str], node_name: str = NODE_NAME) -> None:
    """Check every value of ``paths`` for ``node_name`` as :func:`load_params_files` does.

    The cross-field rules are left out: they hold for the parameters the node ends
    up with, after the ``-p`` overrides of its command line too, and the node checks
    them itself.

    Raises:
        ConfigError: unreadable file, wrong layout, or a bad key (named with its file).
    """
    for path in paths:
        _read_params_file(str(path), node_name)


def default_params_path() -> Optional[Path]:
    """Return the package's ``config/ipt_nav.yaml``, or None when it cannot be found.

    Looked for next to the source tree (a checkout or an editable install),
    then under ``share/ipt_nav/config`` of the install prefix that holds this
    module (colcon), of ``sys.prefix`` (pip) and of every ``AMENT_PREFIX_PATH``
    entry.
    """
    here = Path(__file__).resolve()
    candidates = [here.parent.parent / 'config' / 'ipt_nav.yaml']
    prefixes = [here.parents[4]] if len(here.parents) > 4 else []
    prefixes.append(Path(sys.prefix))
    prefixes += [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    candidates += [p / 'share' / PACKAGE / 'config' / 'ipt_nav.yaml' for p in prefixes]
    return next((p for p in candidates if p.is_file()), None)


def load_config(params_paths: Sequence[str] = ()) -> Tuple[Config, List[str]]:
    """Return the package defaults overlaid with each of ``params_paths`` in turn, and the files.

    A later file overrides what an earlier one set, as the node's repeated
    ``--params-file``.

    Returns:
        ``(cfg, files)``: the configuration and every file read, defaults first.
    Raises:
        ConfigError: a bad file or key (named).
    """
    defaults = default_params_path()
    files = ([str(defaults)] if defaults is not None else []) + [str(p) for p in params_paths]
    return load_params_files(files), files


def _read_params_file(path: str, node_name: str) -> List[Tuple[str, Dict[str, Any]]]:
    """Read the sections of one file that apply to this node.

    Each value is checked on its own (errors name the file).
    """
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.load(stream, Loader=_RclLoader)
    except OSError as exc:
        raise ConfigError(f'cannot read parameter file {path}: {exc.strerror}') from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f'parameter file {path} is not UTF-8 text (byte {exc.start})') \
            from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'parameter file {path} is not valid YAML: {exc}') from None
    try:
        sections = _applying_sections(data, node_name)
        for _, values in sections:
            for name, value in values.items():
                _check_entry(name, value)
    except ConfigError as exc:
        raise ConfigError(f'{path}: {exc}') from None
    return sections


def check_param_override(name: str, text: str) -> None:
    """Check the value of a ``-p name:=text`` override on its own, read as rcl reads it.

    rcl applies ``-p`` after the files, and where the file gave the parameter a value of
    another type it keeps the file's without a word (a quoted ``'0.5'``). Text that is not
    YAML and the ROS_BUILTIN_PARAMETERS are left to rcl and rclpy.

    Raises:
        ConfigError: an unknown name, or a value of the wrong type or out of range.
    """
    try:
        value = yaml.load(text, Loader=_RclLoader)
    except yaml.YAMLError:
        return
    if name in ROS_BUILTIN_PARAMETERS:
        return
    try:
        _check_entry(name, value)
    except ConfigError as exc:
        raise ConfigError(f'-p {name}:={text}: {exc}') from None


def _check_entry(name: str, value: Any) -> None:
    """Check one parameter value as rcl gives it: a known name, its ROS type, its range."""
    if name not in SCHEMA:
        raise ConfigError(f'unknown parameter {name!r}')
    _check_ros_type(SCHEMA[name], value)
    check_value(SCHEMA[name], coerce_value(SCHEMA[name], value))


def _check_ros_type(f: dataclasses.Field, value) -> None:
    """Refuse what rcl would give another type: an integer for a double, mixed arrays."""
    kind = field_type(f)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        raise ConfigError(f'{f.name}: {value!r} is an integer; write {value}.0 (ROS 2 does not '
                          'turn an integer into a double)')
    if kind is tuple and isinstance(value, list) and \
            not all(isinstance(v, float) for v in value):
        raise ConfigError(f'{f.name}: write every value of {value!r} with a decimal point '
                          '(ROS 2 arrays hold one type)')


GROUP_HEADINGS = {'core': 'pipeline: the node, replay and the tools',
                  'node': 'ipt_nav_node only: replay and the tools ignore these'}


def to_params_yaml(cfg: Optional[Config] = None, node_name: str = '/**',
                   params_files: Sequence[str] = ()) -> str:
    """Render ``cfg`` (default: the defaults) as a commented ROS 2 parameter file.

    The header names ``params_files``, the ``--params`` files ``cfg`` was loaded with
    (none: the defaults). The parameters of the ``node`` group (see
    :func:`ipt_nav.config.param`) come under a heading of their own.
    """
    cfg = cfg or Config()
    if params_files:
        options = ''.join(f' --params {p}' for p in params_files)
        source = (f'# Generated by `ipt_nav params{options}`: config/ipt_nav.yaml with those '
                  'files over it.')
    else:
        source = ("# Generated by `ipt_nav params`: the defaults, the paper's values but for "
                  'the additions beyond it\n# (config/paper.yaml switches those back).')
    lines = ['# ipt_nav parameters: a ROS 2 params file, also read by `ipt_nav replay --params`.',
             source, f'{node_name}:', '  ros__parameters:']
    group = 'core'
    for f in fields():
        if f.metadata['group'] != group:
            group = f.metadata['group']
            lines.append(f'    # ---- {GROUP_HEADINGS[group]} ----')
        value = yaml.safe_dump(plain_value(getattr(cfg, f.name)), default_flow_style=True,
                               width=1000).strip()
        if value.endswith('...'):
            value = value[:-3].strip()
        meta = f.metadata
        bounds = f" range [{meta['low']}, {meta['high']}]" if meta['low'] is not None else ''
        lines.append(f"    # {meta['description']}{bounds}")
        lines.append(f'    {f.name}: {value}')
    return '\n'.join(lines) + '\n'


def add_params_argument(parser: argparse.ArgumentParser, what: str = '') -> None:
    """Add the repeatable ``--params YAML`` (a list, read by :func:`load_params_files`)."""
    parser.add_argument('--params', metavar='YAML', action='append', default=[],
                        help=f'ROS 2 parameter file over the defaults{what}; repeat to stack '
                        'files, a later one overriding an earlier one')


def in_range(kind, bounds, unit: str = '', open_low: bool = False):
    """Return an argparse type: ``kind(text)`` within the inclusive ``bounds``.

    With ``open_low`` the lower bound is exclusive (a duration above 0, say).
    """
    low, high = bounds
    label = f"{low:g}{' (exclusive)' if open_low else ''} to {high:g}{unit}"

    def parse(text: str):
        value = kind(text)
        if not (low < value <= high if open_low else low <= value <= high):
            raise argparse.ArgumentTypeError(f'expected {label}, got {text}')
        return value
    parse.__name__ = kind.__name__      # argparse's "invalid int value"
    return parse


def positive_int(text: str) -> int:
    """Parse an argument for argparse: an integer > 0."""
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f'expected a positive integer, got {text}')
    return value


def natural_int(text: str) -> int:
    """Parse an argument for argparse: an integer >= 0."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'expected an integer >= 0, got {text}')
    return value


def positive_float(text: str) -> float:
    """Parse an argument for argparse: a finite number > 0."""
    value = float(text)
    if not 0 < value < math.inf:
        raise argparse.ArgumentTypeError(f'expected a finite number > 0, got {text}')
    return value


def non_negative_float(text: str) -> float:
    """Parse an argument for argparse: a finite number >= 0."""
    value = float(text)
    if not 0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f'expected a finite number >= 0, got {text}')
    return value


def out_dir(text: str) -> str:
    """Parse an output directory for argparse: a directory, or a path where one can be made.

    A path that is, or lies under, something other than a directory is refused, and so is
    an empty one (an unset shell variable; the tools would write into the working directory).
    """
    if not text:
        raise argparse.ArgumentTypeError('expected a directory, got an empty path')
    path = Path(text)
    for part in (path, *path.parents):
        if part.is_dir():
            break
        if os.path.lexists(part):
            where = '' if part == path else f'{part} '
            raise argparse.ArgumentTypeError(f'{text}: {where}exists and is not a directory')
    return text


def add_parser(subparsers) -> None:
    """Register ``ipt_nav params``: print the effective parameters as a params file."""
    parser = subparsers.add_parser(
        'params', help='print the parameters as a ROS 2 params file: the schema defaults, or '
        'what the tools and the node take with --params files (after config/ipt_nav.yaml)')
    add_params_argument(parser, ' of config/ipt_nav.yaml')
    parser.set_defaults(func=_params_command)


def _params_command(args) -> int:
    try:
        cfg = load_config(args.params)[0] if args.params else Config()
    except ConfigError as exc:
        print_error('ipt_nav params', exc)
        return 2
    sys.stdout.write(to_params_yaml(cfg, params_files=args.params))
    return 0
