"""The one pool of local parallel work (probskin.pool): results in order, errors and
dead workers reported, single-threaded BLAS in the workers, a prompt stop on Ctrl-C and SIGTERM,
and no worker outliving its parent."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from probskin.pool import WorkerPool, ordered_map


def _sleep_then_square(task):
    seconds, x = task
    time.sleep(seconds)
    return x * x


def _fail_on_three(x):
    if x == 3:
        raise ValueError(f"Expected no three, got {x}.")
    return x


def _exit_on_two(x):
    if x == 2:
        os._exit(7)  # as a worker killed, or out of memory
    return x


def _threads(_):
    return os.environ.get("OPENBLAS_NUM_THREADS"), os.getpid()


def _big_after_pid(task):
    folder, delay, size = task
    (Path(folder) / f"{os.getpid()}.pid").write_text("")
    time.sleep(delay)
    return b"x" * size


@pytest.mark.parametrize("jobs", [1, 2, 3])
def test_results_come_in_the_order_of_the_tasks_whatever_finishes_first(jobs):
    tasks = [(0.3 if k % 3 == 0 else 0.0, k) for k in range(10)]  # the first of each three is slow
    assert list(ordered_map(_sleep_then_square, tasks, jobs)) == [k * k for k in range(10)]


def test_completed_holds_the_window_and_yields_each_task_once():
    tasks = [(0.4 if k == 0 else 0.0, k) for k in range(12)]
    with WorkerPool(_sleep_then_square, 2) as pool:
        seen = list(pool.completed(tasks, window=3))
    assert sorted(i for i, _, _ in seen) == list(range(12)) and all(ok for _, ok, _ in seen)
    # while task 0 ran, no task past 0 + window started: at most tasks 1 and 2 finished first
    assert [i for i, _, _ in seen].index(0) <= 2


def test_a_task_error_is_raised_here_with_its_type_message_and_worker_traceback():
    with pytest.raises(ValueError, match=r"^Expected no three, got 3\.$") as info:
        list(ordered_map(_fail_on_three, list(range(6)), 2))
    assert "_fail_on_three" in str(info.value.__cause__)  # the traceback in the worker


def test_a_dead_worker_fails_its_task_only_and_a_fresh_worker_runs_the_rest():
    with WorkerPool(_exit_on_two, 2) as pool:
        seen = {i: (ok, value) for i, ok, value in pool.completed(list(range(6)))}
    assert sorted(seen) == list(range(6))
    ok, err = seen[2]
    assert not ok and isinstance(err, ChildProcessError) and str(err) == "exit code 7"
    assert all(seen[i] == (True, i) for i in (0, 1, 3, 4, 5))
    with pytest.raises(ChildProcessError, match="exit code 7"):
        list(ordered_map(_exit_on_two, list(range(6)), 2))


@pytest.mark.parametrize("warm", [None, ("probskin.interrupts",)])
def test_workers_run_single_threaded_blas(warm, monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    with WorkerPool(_threads, 2, warm=warm) as pool:
        seen = [value for _, _, value in pool.completed(list(range(4)))]
    assert {threads for threads, _ in seen} == {"1"}
    assert os.getpid() not in {pid for _, pid in seen}
    assert "OPENBLAS_NUM_THREADS" not in os.environ  # set for the workers only


def test_a_worker_killed_while_it_sends_a_result_is_reported_not_waited_for(tmp_path):
    """A worker that dies half-way through sending a result larger than the pipe's buffer: the
    half-sent message reads as its death, at once."""
    tasks = [(str(tmp_path), 0.0, 10), (str(tmp_path), 0.5, 64 << 20)]
    with WorkerPool(_big_after_pid, 2) as pool:
        results = pool.completed(tasks)
        assert next(results)[:2] == (0, True)  # while the caller holds this, the other worker sends
        deadline = time.monotonic() + 20
        while len(list(tmp_path.glob("*.pid"))) < 2:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        time.sleep(1.5)  # its send now blocks on the full pipe
        (sender,) = [pool.workers[conn] for conn in pool.busy]
        os.kill(sender.pid, signal.SIGKILL)
        index, ok, err = next(results)
    assert (index, ok) == (1, False) and isinstance(err, (ChildProcessError, EOFError, OSError))


_SCRIPT = """\
import os, sys, time
sys.path.insert(0, {tests!r})
from probskin.interrupts import terminate_as_interrupt
from probskin.pool import WorkerPool
import test_pool

def main():
    with terminate_as_interrupt():
        with WorkerPool(test_pool._write_pid_and_sleep, 2, warm={warm!r}, cleanup=True) as pool:
            for item in pool.completed([{folder!r}] * 6):
                print("finished", item[0], flush=True)

if __name__ == "__main__":  # a fork server imports this module again
    try:
        main()
    except KeyboardInterrupt as err:
        print(type(err).__name__, flush=True)
"""


def _write_pid_and_sleep(folder):
    (Path(folder) / f"{os.getpid()}.pid").write_text("")
    time.sleep(60)


def _start(tmp_path, warm):
    script = tmp_path / "run.py"
    folder = tmp_path / "pids"
    folder.mkdir()
    script.write_text(_SCRIPT.format(tests=str(Path(__file__).parent), warm=warm, folder=str(folder)))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    deadline = time.monotonic() + 60
    while len(list(folder.glob("*.pid"))) < 2:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert time.monotonic() < deadline, "the workers never started"
        time.sleep(0.02)
    return proc, [int(p.stem) for p in folder.glob("*.pid")]


def _gone(pids, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        alive = []
        for pid in pids:
            try:
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                continue
            if state != "Z":
                alive.append(pid)
        if not alive:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
@pytest.mark.parametrize("stop", ["ctrl-c", "sigterm"])
@pytest.mark.parametrize("warm", [None, ("probskin.interrupts",)])
def test_ctrl_c_and_sigterm_end_the_running_tasks_within_seconds(tmp_path, stop, warm):
    proc, pids = _start(tmp_path, warm)
    if stop == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the main process and its workers
    else:
        proc.send_signal(signal.SIGTERM)  # the main process only
    out, err = proc.communicate(timeout=30)
    assert out.split() == ["KeyboardInterrupt" if stop == "ctrl-c" else "Terminated"], (out, err[-2000:])
    assert "Traceback" not in err
    assert _gone(pids, 2.0)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
@pytest.mark.parametrize("warm", [None, ("probskin.interrupts",)])
def test_workers_die_with_a_killed_parent(tmp_path, warm):
    proc, pids = _start(tmp_path, warm)
    proc.kill()
    proc.communicate(timeout=30)
    assert _gone(pids, 5.0), "workers outlived their parent"
