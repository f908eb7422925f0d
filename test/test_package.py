"""Package hygiene: the core imports no ROS, flake8 and pep257 pass, the layout is complete."""

import ast
import glob
import os
import re
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROS_MODULES = {'rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs', 'std_srvs',
               'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces', 'rcl_interfaces',
               'ament_index_python', 'rosbags', 'mujoco'}
# Modules allowed to import ROS (node, player), rosbags (bag I/O) and mujoco (simulator).
ALLOWED = {'node.py': {'rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs',
                       'std_srvs', 'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces',
                       'rcl_interfaces'},
           'player.py': {'rclpy', 'rosgraph_msgs'},
           'bag.py': {'rosbags'}}


def imported_roots(path):
    tree = ast.parse(open(path, encoding='utf-8').read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module.split('.')[0]


def test_core_modules_import_no_ros():
    for path in glob.glob(os.path.join(ROOT, 'ipt_nav', '*.py')):
        allowed = ALLOWED.get(os.path.basename(path), set())
        bad = (set(imported_roots(path)) & ROS_MODULES) - allowed
        assert not bad, f'{os.path.basename(path)} imports {sorted(bad)}'


def test_package_xml_declares_the_ros_packages_the_package_imports_and_no_others():
    declared = set(re.findall(r'<exec_depend>(\w+)</exec_depend>',
                              open(os.path.join(ROOT, 'package.xml')).read()))
    imported = set()
    for path in glob.glob(os.path.join(ROOT, 'ipt_nav', '**', '*.py'), recursive=True):
        imported |= set(imported_roots(path)) & ROS_MODULES
    # rosbags and mujoco come from pip (no rosdep key); builtin_interfaces with rclpy; std_msgs
    # for the Header of every message the node publishes.
    assert imported - {'rosbags', 'mujoco', 'builtin_interfaces'} | {'std_msgs'} == \
        {d for d in declared if not d.startswith('python3')}, sorted(imported)


CORE_MODULES = ('camera', 'classifier', 'config', 'draw', 'edges', 'features', 'geometry',
                'messages', 'occupancy', 'odometry', 'pipeline', 'steering', 'supervision',
                'synth')


def test_core_modules_load_only_the_standard_library_numpy_and_cv2():
    # Transitively, in a fresh interpreter: what importing the algorithm modules loads.
    code = ('import sys; before = set(sys.modules); '
            + '; '.join(f'import ipt_nav.{m}' for m in CORE_MODULES)
            + '; print(" ".join(sorted({n.split(".")[0] for n in set(sys.modules) - before})))')
    loaded = set(subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                                text=True, check=True).stdout.split())
    # numpy's compiled parts load the Cython runtime.
    other = {n for n in loaded - set(sys.stdlib_module_names) if not n.startswith('_cython_')}
    assert other <= {'ipt_nav', 'numpy', 'cv2', 'cython_runtime'}, sorted(other)


def test_sim_is_the_only_user_of_mujoco():
    for path in glob.glob(os.path.join(ROOT, 'ipt_nav', '**', '*.py'), recursive=True):
        if os.sep + 'sim' + os.sep in path:
            continue
        assert 'mujoco' not in set(imported_roots(path)), path


def test_flake8_clean():
    result = subprocess.run([sys.executable, '-m', 'flake8', 'ipt_nav', 'test', 'scripts',
                             'setup.py'], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


# ament_pep257's default 'ament' convention, over every .py file as ament_pep257 takes them
# (pydocstyle's own default --match leaves out the test_*.py files).
AMENT_PEP257 = ['--convention=pep257',
                '--add-ignore=D100,D101,D102,D103,D104,D105,D106,D107,D203,D212,D404',
                r'--match=.*\.py', r'--match-dir=[^\._].*']


def test_pep257_clean():
    result = subprocess.run([sys.executable, '-m', 'pydocstyle', *AMENT_PEP257, 'ipt_nav', 'test',
                             'scripts', 'setup.py'], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_required_layout():
    for name in ('package.xml', 'setup.py', 'setup.cfg', 'ipt_nav', 'config', 'test', 'bags',
                 'resource/ipt_nav', 'README.md', '.ci/run', 'config/ipt_nav.yaml'):
        assert os.path.exists(os.path.join(ROOT, name)), name


def test_readme_layout_names_every_module():
    readme = open(os.path.join(ROOT, 'README.md'), encoding='utf-8').read()
    table = readme[readme.index('## Layout'):]
    table = table[:table.index('\n\n', table.index('| module'))]
    named = set(re.findall(r'`([\w/]+\.py|sim/)`', table))
    modules = {os.path.basename(p) for p in glob.glob(os.path.join(ROOT, 'ipt_nav', '*.py'))}
    missing = modules - {'__init__.py', '__main__.py'} - named
    assert not missing and 'sim/' in named, f'not in the README layout: {sorted(missing)}'


def _heading_slugs(path):
    """Return GitHub's anchors of a Markdown file's headings."""
    titles = re.findall(r'^#+ (.+)$', open(path, encoding='utf-8').read(), re.MULTILINE)
    return {re.sub(r'[^\w -]', '', s).strip().lower().replace(' ', '-') for s in titles}


@pytest.mark.parametrize('doc', ['README.md'] + sorted(
    os.path.join('doc', f) for f in os.listdir(os.path.join(ROOT, 'doc')) if f.endswith('.md')))
def test_markdown_links_reach_their_files_and_headings(doc):
    source = os.path.join(ROOT, doc)
    links = re.findall(r'\]\(((?!https?:)[^)#\s]*)(?:#([\w-]+))?\)',
                       open(source, encoding='utf-8').read())
    for path, heading in links:
        target = os.path.join(os.path.dirname(source), path) if path else source
        assert os.path.exists(target), f'{doc}: {path}'
        if heading:
            assert heading in _heading_slugs(target), f'{doc}: {path}#{heading}'
    if doc == 'README.md':
        assert links


@pytest.mark.parametrize('name', ['README.md'] + sorted(
    os.path.join('doc', f) for f in os.listdir(os.path.join(ROOT, 'doc')) if f.endswith('.md')))
def test_prose_lines_fit_99_columns_but_table_rows(name):
    lines = open(os.path.join(ROOT, name), encoding='utf-8').read().splitlines()
    long = [n for n, line in enumerate(lines, 1) if len(line) > 99 and not line.startswith('|')]
    assert not long, f'{name} lines over 99 columns: {long}'


def test_sourcing_bootstrap_keeps_the_callers_shell_options():
    # The README has users source it in their own shell: no strict mode is left on, and a
    # strict caller stays strict (a `false` after it still ends the script).
    env = {k: v for k, v in os.environ.items() if k != 'VIRTUAL_ENV'}
    script = (f'. {ROOT}/scripts/bootstrap.sh && false; echo "flags=$-"; '
              'shopt -qo pipefail && echo pipefail; echo "range=$ROS_AUTOMATIC_DISCOVERY_RANGE"')
    out = subprocess.run(['bash', '-c', script], capture_output=True, text=True, timeout=600,
                         env=env)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split()
    flags = next(line for line in lines if line.startswith('flags='))
    assert not {'e', 'u'} & set(flags[6:]) and 'pipefail' not in lines
    assert 'range=LOCALHOST' in lines
    strict = (f'set -euo pipefail; . {ROOT}/scripts/bootstrap.sh; echo "flags=$-"; '
              'shopt -qo pipefail && echo pipefail; false; echo after')
    out = subprocess.run(['bash', '-c', strict], capture_output=True, text=True, timeout=600,
                         env=env)
    lines = out.stdout.split()
    flags = next(line for line in lines if line.startswith('flags='))
    assert out.returncode == 1 and {'e', 'u'} <= set(flags[6:]) and 'pipefail' in lines
    assert 'after' not in lines


def _stand_in_project(tmp_path, python: str):
    """Copy the set-up files over a stand-in venv whose python runs the sh code ``python``.

    Its calls are logged in ``tmp_path / 'calls'``.
    """
    for name in ('scripts/bootstrap.sh', 'requirements.txt', 'constraints.txt', 'setup.py',
                 'setup.cfg'):
        (tmp_path / name).parent.mkdir(exist_ok=True)
        shutil.copy(os.path.join(ROOT, name), tmp_path / name)
    bin_dir = tmp_path / '.venv' / 'bin'
    bin_dir.mkdir(parents=True)
    (bin_dir / 'python').write_text(f'#!/bin/sh\necho "$*" >> {tmp_path}/calls\n{python}\n')
    (bin_dir / 'pip').write_text('#!/bin/sh\n')
    (bin_dir / 'activate').write_text('')
    for stub in ('python', 'pip'):
        (bin_dir / stub).chmod(0o755)


def _installs(tmp_path, script: str = '. {root}/scripts/bootstrap.sh'):
    """Run ``script`` in bash; return its result and the editable installs it made."""
    out = subprocess.run(['bash', '-c', script.format(root=tmp_path)], capture_output=True,
                         text=True, timeout=600)
    calls = tmp_path / 'calls'
    text = calls.read_text() if calls.exists() else ''
    calls.unlink(missing_ok=True)
    return out, text.count('install -q --no-deps -e')


def test_bootstrap_reinstalls_when_the_package_definition_changes(tmp_path):
    _stand_in_project(tmp_path, 'exit 0')
    assert _installs(tmp_path)[1] == 1 and _installs(tmp_path)[1] == 0
    with open(tmp_path / 'setup.py', 'a') as f:
        f.write('# a new entry point\n')
    assert _installs(tmp_path)[1] == 1


def test_a_failed_install_stops_the_callers_command_and_is_retried(tmp_path):
    # pip fails (no network, say): as the README sources it, the next command must not run.
    _stand_in_project(tmp_path, 'case "$*" in *"-r "*) exit 1 ;; esac')
    out, _ = _installs(tmp_path, '. {root}/scripts/bootstrap.sh && echo next')
    assert out.returncode == 1 and 'next' not in out.stdout
    assert 'bootstrap: set-up failed' in out.stderr
    assert not (tmp_path / '.venv' / '.requirements.sha').exists()
    out, _ = _installs(tmp_path, 'if . {root}/scripts/bootstrap.sh; then echo ok; fi')
    assert 'ok' not in out.stdout and 'installing Python packages' in out.stderr   # again


def sub_commands(parser, prefix=()):
    """(command words, parser) of every leaf sub-command under an argparse ``parser``."""
    import argparse
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix, parser
    for action in subs:
        for name, sub in action.choices.items():
            yield from sub_commands(sub, prefix + (name,))


def test_readme_names_every_command_line_option():
    from ipt_nav.cli import build_parser
    readme = open(os.path.join(ROOT, 'README.md'), encoding='utf-8').read()
    missing = [f"ipt_nav {' '.join(words)} {option}"
               for words, parser in sub_commands(build_parser())
               for action in parser._actions for option in action.option_strings
               if option.startswith('--') and option != '--help'
               and not re.search(re.escape(option) + r'(?![\w-])', readme)]
    assert not missing, missing


def test_concurrent_test_runs_get_their_own_domain_pairs():
    from domains import claim_domain_pair
    mine = int(os.environ['ROS_DOMAIN_ID'])      # conftest.py claimed it for this process
    assert 2 <= mine <= 58 and mine % 2 == 0
    # Another process starting from this process's pair (as one whose pid matches it
    # modulo the pair count would) skips it while this process runs.
    code = ('import sys; sys.path.insert(0, sys.argv[1]); from domains import claim_domain_pair; '
            'print(claim_domain_pair(int(sys.argv[2]))[0])')
    start = (mine - 2) // 2
    other = subprocess.run([sys.executable, '-c', code, os.path.join(ROOT, 'test'), str(start)],
                           capture_output=True, text=True, check=True)
    assert int(other.stdout) not in (mine, 0) and int(other.stdout) % 2 == 0
    # Released with its process: free again for the next one, taken again here.
    again, lock = claim_domain_pair(int(other.stdout) // 2 - 1)
    try:
        assert again == int(other.stdout)
    finally:
        lock.close()


def test_a_hanging_test_ends_the_run_with_its_traceback(tmp_path):
    # With this suite's conftest.py, which arms the guard (hang_guard.py).
    shutil.copy(os.path.join(ROOT, 'test', 'conftest.py'), tmp_path)
    (tmp_path / 'test_hang.py').write_text(
        'import time\n\n\ndef test_quick():\n    pass\n\n\n'
        'def test_never_returns():\n    time.sleep(600)\n')
    env = dict(os.environ, IPT_NAV_TEST_HANG_S='3', PYTHONPATH=os.path.join(ROOT, 'test'))
    run = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                          str(tmp_path)], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=120)
    assert run.returncode == 1
    assert 'Timeout' in run.stderr and 'test_never_returns' in run.stderr
    # The guard is re-armed per test: the quick test before it passed.
    assert run.stdout.startswith('.')
