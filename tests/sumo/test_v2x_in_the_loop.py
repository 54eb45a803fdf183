"""V2X in the engine loop with real SUMO and a real Zenoh bus: determinism, split mode, security, floods."""

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.episode import run_episode
from cosim.scenario import load_scenario
from cosim.split import spawn_world
from v2x.affinity import one_core

ROOT = Path(__file__).resolve().parents[2]
WET = ROOT / "scenarios" / "wet_curve.yaml"
SHORT = ["duration_s=16", "controller.kind=mpc"]


def run(*overrides):
    sc = load_scenario(WET, [*SHORT, *overrides])
    res = run_episode(sc, sc.episodes()[0])
    assert res.error is None, res.error
    return res


def cli(tmp_path, name, *extra):
    out = tmp_path / name
    argv = ["run", str(WET), "--out", str(out)]
    for s in SHORT:
        argv += ["--set", s]
    assert main(argv + list(extra)) == 0
    return out


def test_messages_reach_the_world_model_and_the_scheduler():
    res = run("scheduler.kind=v2x")
    tr = res.trace
    rx = res.summary["v2x"]["receiver"]
    assert rx["accepted"] > 100 and res.summary["v2x"]["sent"]["v2x_sent"] >= rx["accepted"]
    # before the curve the RSU's warning and the vehicles ahead tell the ego the wet friction ahead
    ahead = np.isfinite(tr["mu_est"]) & (tr["s"] < 280) & (tr["s"] > 200)
    assert np.any(ahead) and np.nanmin(tr["mu_est"][ahead]) < 0.7
    assert np.nanmin(tr["lambda"]) < 12.0  # the V2X signal moved authority toward the MPC
    assert np.nanmax(tr["mu_est_age"]) < 5.0


def test_same_seed_same_bytes_and_split_mode_is_byte_identical(tmp_path):
    a, b = cli(tmp_path, "a"), cli(tmp_path, "b")
    cpus = os.sched_getaffinity(0)
    split = cli(tmp_path, "split", "--split")
    assert os.sched_getaffinity(0) == cpus  # --split ran both processes on one core, then gave it back
    for f in ("trace.csv", "metrics.json"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
        assert (a / f).read_bytes() == (split / f).read_bytes(), f
    assert (a / "v2x_timeline.png").is_file() and (a / "route_map.png").is_file()


def test_one_core_pins_every_thread_and_the_spawned_world(tmp_path):
    from cosim.v2x_tls import make_tls_files

    make_tls_files(tmp_path / "tls")
    before = os.sched_getaffinity(0)
    worker = threading.Thread(target=time.sleep, args=(1.0,))
    worker.start()  # a thread that exists before the pinning is moved too
    with one_core() as cpu:
        assert cpu in before
        tids = [int(t) for t in os.listdir("/proc/self/task")]
        assert all(os.sched_getaffinity(t) == {cpu} for t in tids if os.path.isdir(f"/proc/self/task/{t}"))
        proc, _ = spawn_world(str(WET), SHORT, tmp_path / "tls", cpu=cpu)
        try:
            assert os.sched_getaffinity(proc.pid) == {cpu}
        finally:
            proc.kill()
            proc.wait()
    worker.join()
    assert os.sched_getaffinity(0) == before


def test_other_seed_other_channel():
    a, b = run(), run("seed=1")
    assert not np.array_equal(a.trace["v2x_lost"], b.trace["v2x_lost"]) or \
        not np.array_equal(a.trace["mu_est"], b.trace["mu_est"], equal_nan=True)


def test_spoofed_dry_road_messages_are_rejected_and_change_nothing():
    clean = run("scheduler.kind=all", "controller.mpc.v2x_adapted=true")
    spoofed = run("scheduler.kind=all", "controller.mpc.v2x_adapted=true",
                  "v2x.spoofers=[{s_range_m: [280, 530], mu: 1.0, rate_hz: 20}]")
    rx = spoofed.summary["v2x"]["receiver"]
    assert rx["untrusted_key"] >= 20 * 15
    assert rx["accepted"] == clean.summary["v2x"]["receiver"]["accepted"]
    for col in ("e_y", "e_psi", "delta", "lambda", "mu_est", "mu_est_age"):
        np.testing.assert_array_equal(spoofed.trace[col], clean.trace[col], err_msg=col)
    assert spoofed.metrics == clean.metrics


def test_a_blackout_keeps_the_reported_curve_ahead_and_lambda_below_nominal():
    """Links down 6-16 s while the wet curve (reached at t = 14 s) lies ahead: what was reported stays
    tied to the curve, its confidence fading with age, and lambda does not return to nominal."""
    sc = load_scenario(WET, [*SHORT, "scheduler.kind=v2x", "v2x.weather_service=null",
                             "v2x.channel.outages=[{t_start_s: 6.0, t_end_s: 16.0}]"])
    tr = run_episode(sc, sc.episodes()[0]).trace
    assert np.nanmin(tr["lambda"][tr["t"] < 6.0]) < 12.0  # the wet curve ahead was reported before the blackout
    blackout = (tr["t"] > 6.1) & (tr["t"] < 15.9)
    assert np.all(tr["v2x_delivered"][blackout] == 0)
    assert np.all(np.isfinite(tr["mu_est"][blackout]))  # still known ...
    assert np.all(np.diff(tr["mu_est_age"][blackout]) > 0)  # ... ageing ...
    assert np.all(np.diff(tr["mu_est_conf"][blackout]) <= 0)  # ... with a fading confidence
    assert np.nanmax(tr["lambda"][blackout]) < 12.0
    # a hazard was reported, then every source fell silent: the degraded lambda once the link counts as lost
    lost = blackout & (tr["t"] > 6.0 + sc.scheduler.link_loss.after_s + sc.scheduler.down_time_s + 0.05)
    assert lost.sum() > 100 and np.all(tr["lambda"][lost] <= sc.scheduler.link_loss.lam_degraded + 1e-9)


def test_losing_every_source_after_the_iced_bend_was_passed_gives_the_degraded_lambda():
    """blackout.yaml with the links down from 15 s to the end: once the iced bend is behind the ego
    (s > 1001 m, t > 40.1 s) nothing is reported ahead, and lambda is the degraded one, not nominal."""
    sc = load_scenario(ROOT / "scenarios" / "blackout.yaml",
                       ["scheduler.kind=v2x", "v2x.channel.outages=[{t_start_s: 15.0, t_end_s: 60.0}]"])
    tr = run_episode(sc, sc.episodes()[0]).trace
    passed = np.isfinite(tr["lambda"]) & (tr["s"] > 1010.0)
    assert passed.sum() > 100
    assert np.all(tr["g_v2x"][passed] == 1.0)  # no hazard ahead any more
    np.testing.assert_allclose(tr["lambda"][passed], sc.scheduler.link_loss.lam_degraded)


def test_where_v2x_never_spoke_lambda_stays_nominal():
    sc = load_scenario(WET, [*SHORT, "scheduler.kind=v2x", "v2x.weather_service=null", "v2x.vehicles=null",
                             "v2x.rsus=[]"])
    tr = run_episode(sc, sc.episodes()[0]).trace
    assert np.all(tr["v2x_accepted"][np.isfinite(tr["lambda"])] == 0)
    assert np.all(tr["lambda"][np.isfinite(tr["lambda"])] == 12.0)


def flooder(n: int, at_s: float):
    """An attacker no scenario may declare (source rates are bounded): n untrusted messages in one step."""
    from cosim.v2x_sources import Declared, SourceKind
    from v2x.messages import FrictionMethod, FrictionReport, MessageKind, Position
    from v2x.sources import Outgoing

    def build(config, ctx):
        def due(t_s, sample):
            if not at_s <= t_s < at_s + 0.04:
                return []
            report = FrictionReport(station_id=666, generation_time_s=t_s, position=Position(sample.x_m, sample.y_m),
                                    lane_id="flood", mu=1.0, mu_sigma=0.01, method=FrictionMethod.DEVICE_FRICTION)
            return [Outgoing("flooder", MessageKind.FRICTION, report, (sample.x_m, sample.y_m))] * n
        return [due]

    return SourceKind(lambda config: [Declared("flooder", MessageKind.FRICTION, trusted=False)], build)


@pytest.mark.slow
def test_a_burst_of_100000_messages_does_not_stall_the_loop_nor_touch_its_state(monkeypatch):
    from cosim import v2x_sources

    clean = run("duration_s=3")
    monkeypatch.setitem(v2x_sources.SOURCES, "flooder", flooder(100_000, 1.0))  # one step of 100 000
    flooded = run("duration_s=3")
    sent = flooded.summary["v2x"]["sent"]
    assert sent["v2x_sent"] - clean.summary["v2x"]["sent"]["v2x_sent"] == 100_000
    assert sent["v2x_dropped"] == 100_000 - 64  # the per-source bound of one step, counted
    assert flooded.summary["v2x"]["receiver"]["untrusted_key"] == 64
    for col in ("e_y", "delta", "mu_est", "lambda"):  # the loop kept going and lost none of its own state
        np.testing.assert_array_equal(flooded.trace[col], clean.trace[col], err_msg=col)
    assert len(flooded.trace["t"]) == 61


def test_a_source_at_ten_times_its_rate_keeps_the_loop_going():
    fast = run("duration_s=5", "v2x.vehicles.rate_hz=100", "v2x.vehicles.equipped_share=1.0")
    assert len(fast.trace["t"]) == 101 and fast.error is None
    rx = fast.summary["v2x"]["receiver"]
    assert rx["accepted"] > 0 and fast.summary["v2x"]["sent"]["v2x_sent"] >= rx["accepted"]


def test_rejections_by_reason_are_in_metrics(tmp_path):
    out = cli(tmp_path, "m", "--set", "v2x.spoofers=[{s_range_m: [280, 530]}]")
    v2x = json.loads((out / "metrics.json").read_text())["episodes"][0]["v2x"]
    assert v2x["receiver"]["untrusted_key"] > 0 and "bad_signature" in v2x["receiver"]
    assert set(v2x["sent"]) == {"v2x_sent", "v2x_lost", "v2x_dropped"}


def test_world_and_ego_that_disagree_on_v2x_fail_with_one_clear_error(tmp_path):
    from cosim.split import open_split_session
    from cosim.v2x_keys import Keyring
    from cosim.v2x_tls import make_tls_files
    from cosim.world import RemoteWorld

    tls = make_tls_files(tmp_path / "tls")
    proc, endpoint = spawn_world(str(WET), [*SHORT, "v2x.enabled=false"], tmp_path / "tls")
    session = open_split_session(connect=[endpoint], tls=tls["ego"])
    try:
        sc = load_scenario(WET, SHORT)  # V2X on here
        res = run_episode(sc, sc.episodes()[0], RemoteWorld(session, Keyring.generate(sc.v2x)))
        assert res.error == "split: the world and ego processes disagree on v2x.enabled"
    finally:
        session.close()
        proc.wait(timeout=30)


@pytest.mark.slow
def test_cosim_world_waits_for_its_ego_past_the_links_timeout_unless_given_one(tmp_path, monkeypatch):
    """A world started on its own (`cosim world`) is a server: by default it waits until the ego comes."""
    import cosim.split as split
    from cosim.errors import CosimError
    from cosim.split import open_split_session, serve_world
    from cosim.v2x_keys import Keyring
    from cosim.v2x_tls import make_tls_files
    from cosim.world import RemoteWorld
    from v2x.sessions import free_tcp_endpoint

    monkeypatch.setattr(split, "TIMEOUT_S", 5.0)  # the link's other waits: the test outlasts them
    keys = tmp_path / "keys.json"
    Keyring.generate(load_scenario(WET).v2x).save(keys)
    tls = make_tls_files(tmp_path / "tls")
    sc = load_scenario(WET, [*SHORT, "duration_s=4", f"v2x.keys={keys}"])
    t0 = time.monotonic()
    with pytest.raises(CosimError, match="no peer for the road frames after 1 s"):
        serve_world(sc, free_tcp_endpoint(protocol="tls"), tls["world"], wait_s=1.0)
    assert time.monotonic() - t0 < 5.0
    endpoint = free_tcp_endpoint(protocol="tls")
    served = []
    world = threading.Thread(target=lambda: served.append(serve_world(sc, endpoint, tls["world"])), daemon=True)
    world.start()
    time.sleep(7.0)  # past TIMEOUT_S
    assert world.is_alive()
    session = open_split_session(connect=[endpoint], tls=tls["ego"])
    try:
        res = run_episode(sc, sc.episodes()[0], RemoteWorld(session))
    finally:
        session.close()
    world.join(timeout=30)
    assert res.error is None and served == [0]


@pytest.mark.slow
def test_a_world_process_killed_mid_run_is_reported_within_two_seconds(tmp_path):
    """kill -9 of `cosim world`: the ego ends the episode with the cause, not after the 30 s timeout."""
    import signal

    from cosim.split import open_split_session
    from cosim.v2x_keys import Keyring
    from cosim.v2x_tls import make_tls_files
    from cosim.world import RemoteWorld

    keys = tmp_path / "keys.json"
    Keyring.generate(load_scenario(WET).v2x).save(keys)
    tls = make_tls_files(tmp_path / "tls")
    long = ["duration_s=90", "controller.kind=mpc", f"v2x.keys={keys}"]  # both processes hold the run's keys
    proc, endpoint = spawn_world(str(WET), long, tmp_path / "tls")
    session = open_split_session(connect=[endpoint], tls=tls["ego"])
    killed_at = []

    def kill_soon():  # once the world serves the episode (its token is up), a second into the run
        while not list(session.liveliness().get("cosim/wet_curve-0/alive/world", timeout=1.0)):
            time.sleep(0.1)
        time.sleep(1.0)
        killed_at.append(time.monotonic())
        os.kill(proc.pid, signal.SIGKILL)

    try:
        sc = load_scenario(WET, long)
        threading.Thread(target=kill_soon, daemon=True).start()
        res = run_episode(sc, sc.episodes()[0], RemoteWorld(session))
        ended = time.monotonic()
    finally:
        session.close()
        proc.wait(timeout=30)
    assert killed_at and res.error is not None and "the other process is gone" in res.error, res.error
    assert ended - killed_at[0] < 2.0
    assert 0 < len(res.trace["t"]) < 1801  # the partial trace is kept


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(c) for c in (task / "children").read_text().split()]
    return kids


@pytest.mark.slow
def test_sigint_to_a_split_run_ends_both_processes_keeps_the_partial_run(tmp_path):
    import signal
    import subprocess
    import sys

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(WET), "--split", "--out", str(out),
           "--set", "duration_s=120", "--set", "controller.kind=mpc"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60

    def world_args() -> tuple[list[int], list[str]]:
        """The world process and its command line, once it has one of its own (a child seen between fork and
        exec still shows its parent's)."""
        for pid in _children(proc.pid):
            try:
                args = Path(f"/proc/{pid}/cmdline").read_text().split("\0")
            except OSError:
                continue
            if "--listen" in args and "--tls" in args:
                return [pid], args
        return [], []

    world, args = world_args()
    while not world and time.monotonic() < deadline:
        time.sleep(0.1)
        world, args = world_args()
    assert world, "the world process did not start"
    from cosim.split import open_split_session
    from cosim.v2x_tls import role_files

    # the run's certificates (the same user's), from the world's command line
    watcher = open_split_session(connect=[args[args.index("--listen") + 1]],
                                 tls=role_files(Path(args[args.index("--tls") + 1]), "ego"))
    try:  # the run is under way once the world serves the episode (its liveliness token is up)
        while not list(watcher.liveliness().get("cosim/wet_curve-0/alive/world", timeout=1.0)):
            assert time.monotonic() < deadline
        time.sleep(1.0)
    finally:
        watcher.close()
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 2.0 + 0.5  # + the interpreter's own exit
    assert proc.returncode == 130
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and "partial run kept" in err, err
    assert not Path(f"/proc/{world[0]}").exists() or "zombie" in Path(f"/proc/{world[0]}/status").read_text()
    rows = (out / "trace.csv").read_text().splitlines()
    assert 2 <= len(rows) < 2402  # header + the steps that ran (and x at the stop), not the whole 120 s
    assert json.loads((out / "metrics.json").read_text())["episodes"][0]["error"].startswith("interrupted")


@pytest.mark.slow
def test_markers_from_a_second_world_certificate_holder_are_counted_and_fail_the_run(tmp_path):
    """A leaked world certificate passes TLS and the ACL; its step markers are counted, never used, and fail the run.

    The rogue is a Zenoh client of the world's session (the world routes for its clients, as the
    ego sees) and puts empty markers for steps 0..999 on the run's marker key, the attack that
    suppressed 819 of 859 messages when markers were taken from the bus.
    """
    import msgspec

    from cosim.split import open_split_session
    from cosim.v2x_keys import Keyring
    from cosim.v2x_tls import make_tls_files
    from cosim.world import RemoteWorld
    from v2x.bus import step_key
    from v2x.lockstep import StepMarker
    from v2x.sessions import session_config

    keys = tmp_path / "keys.json"
    Keyring.generate(load_scenario(WET).v2x).save(keys)
    tls = make_tls_files(tmp_path / "tls")
    over = [*SHORT, f"v2x.keys={keys}"]
    proc, endpoint = spawn_world(str(WET), over, tmp_path / "tls")
    session = open_split_session(connect=[endpoint], tls=tls["ego"])
    config = session_config(connect=[endpoint], tls=tls["world"])
    config.insert_json5("mode", '"client"')
    injected = 1000

    def open_rogue():
        import zenoh

        deadline = time.monotonic() + 30
        while True:  # the world process may not listen yet
            try:
                return zenoh.open(config)
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)

    def world_with_rogue(rogue, at_step: int):
        """RemoteWorld whose road, at ``at_step``, first lets the rogue put its burst: the attack lands at the same
        point of every run, however fast the run goes (a sleep after the world came up may land after the end)."""
        import zenoh

        remote = RemoteWorld(session)

        def factory(scenario, spec, stack):
            env = remote(scenario, spec, stack)
            advance = env.road.advance

            def advance_after_the_burst(k):
                if k == at_step:
                    # BLOCK, as the bus's own publishers: every marker reaches the ego (Zenoh's default DROP may
                    # lose some of a burst in transit, which could only weaken the attack)
                    for m in range(injected):
                        rogue.put(step_key("wet_curve-0"), msgspec.msgpack.encode(StepMarker(m, {})),
                                  congestion_control=zenoh.CongestionControl.BLOCK)
                return advance(k)

            env.road.advance = advance_after_the_burst
            return env

        return factory

    try:
        sc = load_scenario(WET, over)
        with open_rogue() as rogue:
            res = run_episode(sc, sc.episodes()[0], world_with_rogue(rogue, at_step=10))
    finally:
        session.close()
        proc.wait(timeout=30)
    assert res.error is not None and "the lockstep was disturbed" in res.error, res.error
    m = res.summary["v2x"]["markers"]
    assert m["expected"] == len(res.trace["t"]) - 1  # one per step (the trace has x at the end too)
    assert m["received"] + m["unplaced"] - m["expected"] == injected  # every injected marker is counted
    per_step = res.trace["v2x_markers_received"][:-1]
    assert np.all(per_step >= 1) and np.sum(per_step == 2) > 0
    clean = run(f"v2x.keys={keys}")  # embedded, undisturbed: the ego saw the same messages, step for step
    for col in ("v2x_delivered", "v2x_accepted", "mu_est", "e_y", "delta"):
        np.testing.assert_array_equal(res.trace[col], clean.trace[col], err_msg=col)
    assert np.all(clean.trace["v2x_markers_received"][:-1] == 1)
    assert clean.summary["v2x"]["markers"] == {"expected": m["expected"], "received": m["expected"], "unplaced": 0}
