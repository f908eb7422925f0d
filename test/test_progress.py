"""The progress line of the command-line tools: in place on a terminal, whole lines in logs.

And how they stop a child process.
"""

import io
import signal
import subprocess
import sys

import pytest

from ipt_nav import bench, cli, dmap, evaluate, player, progress, replay
from ipt_nav.progress import ProgressLine, stop_process


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize('total', [20, 0.5])
def test_a_log_gets_a_line_at_every_tenth_and_the_final_one(total):
    log = io.StringIO()
    meter = ProgressLine(total, log)
    for done in range(1, 20):
        meter.update(done * total / 20, f'{done}/20')
    meter.update(total, '20/20', final=True)
    meter.update(total, '20/20', final=True)    # the same line again is not repeated
    assert log.getvalue().splitlines() == [f'{n}/20' for n in range(2, 21, 2)]
    assert '\r' not in log.getvalue()


def test_a_terminal_gets_one_line_rewritten_in_place_and_ended():
    tty = Terminal()
    meter = ProgressLine(3, tty)
    meter.update(1, 'one')
    meter.update(2, 'two')          # within 0.2 s of the last: not shown
    meter.update(3, 'three', final=True)
    assert tty.getvalue() == '\rone\rthree\n'


def test_a_terminal_line_is_rewritten_at_most_every_fifth_of_a_second(monkeypatch):
    now = iter([10.0, 10.125, 10.25, 10.3125, 10.5])
    monkeypatch.setattr(progress.time, 'monotonic', lambda: next(now))
    tty = Terminal()
    meter = ProgressLine(5, tty)
    for done in range(1, 6):
        meter.update(done, str(done))
    assert tty.getvalue() == '\r1\r3\r5'


def test_no_stream_and_no_total():
    ProgressLine(0, None).update(1, 'x', final=True)
    log = io.StringIO()
    ProgressLine(0, log).update(0, 'done', final=True)
    assert log.getvalue() == 'done\n'


def test_sim_drive_writes_whole_progress_lines_to_a_log(tmp_path, capsys):
    assert cli.main(['sim', 'drive', '--world', 'scenario1', '--inprocess', '--duration', '1',
                     '--render-factor', '1', '--no-shadows', '--debug-every', '0',
                     '--out', str(tmp_path)]) == 0
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert '\r' not in captured.err and 2 <= len(lines) <= 11
    assert lines[-1].split()[:2] == ['1.0', 's'] and lines[-1].endswith('collisions')
    assert '"duration_s": 1.0' in captured.out


@pytest.mark.parametrize('module, name, command', [
    (replay, 'replay', 'replay'), (player, 'play', 'play'), (evaluate, 'score_bag', 'eval'),
    (evaluate, 'score_bag', 'train'), (dmap, 'discrepancy_map', 'dmap'),
    (bench, '_synthetic_run', 'bench')])
def test_ctrl_c_ends_every_command_with_one_line_and_code_130(module, name, command, tmp_path,
                                                              capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(module, name, interrupted)
    bag = tmp_path / 'bag.mcap'         # never opened: eval and train only check it exists
    bag.touch()
    argv = [command] + ([str(bag)] if command in ('replay', 'play', 'eval', 'train') else [])
    if command in ('replay', 'eval', 'train'):
        argv += ['--out', str(tmp_path / ('o.yaml' if command == 'train' else 'out'))]
    try:
        code = cli.main(argv)
    except KeyboardInterrupt:
        pytest.fail(f'Ctrl-C escaped ipt_nav {command}')
    assert code == 130
    assert capsys.readouterr().err.strip().splitlines() == [f'ipt_nav {command}: interrupted']
    assert not (tmp_path / 'o.yaml').exists()


def test_stop_process_kills_a_child_that_ignores_the_signal():
    code = ('import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); '
            'print("ready", flush=True); time.sleep(60)')
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == 'ready\n'    # the handler is in place
    assert stop_process(proc, timeout_s=0.5) == -signal.SIGKILL
    proc.stdout.close()


def test_stop_process_returns_the_code_of_a_child_that_exited():
    proc = subprocess.Popen([sys.executable, '-c', 'raise SystemExit(3)'])
    proc.wait()
    assert stop_process(proc) == 3
    quits = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
    assert stop_process(quits) == -signal.SIGTERM
