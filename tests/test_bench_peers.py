"""The PlaCo / TSID peer workers and their client (viip.bench_peers).

Always: the client's protocol against fake workers (tiny scripts written here, run with this
venv's Python), the workers' shared loop (worker_common.serve) with a fake peer, the
configuration mapping onto a model whose free joint is placed differently.
With the peer venvs built (``make bench-peers``): a real set-up + 10 timed steps + the COM
convergence check per peer and robot; skipped otherwise, with the reason."""

import sys
import textwrap

import numpy as np
import pytest

from viip.bench_peers import client
from viip.bench_peers.client import PeerError, PeerProcess, find_peer_python

FAKE = textwrap.dedent('''
    import json, sys, time
    for line in sys.stdin:
        msg = json.loads(line)
        cmd = msg["cmd"]
        if cmd == "setup":
            out = {"ok": True, "nv": 26, "variables": 26, "equalities": 0, "inequalities": 40, "echo": msg}
        elif cmd == "time":
            out = {"ok": True, "ns": [1000 + i for i in range(msg["n"] - (msg["warmup"] == 99))]}
        elif cmd == "converge":
            out = {"ok": True, "com_error": 1e-6 * msg["steps"] + msg["offset"][0]}
        elif cmd == "fail":
            out = {"ok": False, "error": "no model at /nowhere"}
        elif cmd == "die":
            print("Segmentation fault (pretend)", file=sys.stderr, flush=True)
            sys.exit(3)
        elif cmd == "sleep":
            time.sleep(30)
            continue
        elif cmd == "garbage":
            print("Loading model: hoap1.xml", flush=True)
            continue
        elif cmd == "quit":
            print(json.dumps({"ok": True}), flush=True)
            break
        print(json.dumps(out), flush=True)
''')

# a peer served by the real worker loop (worker_common.main); it writes to fd 1 as PlaCo's C++
# code does, and prints: neither may reach the replies
FAKE_PEER = textwrap.dedent('''
    import os, sys
    sys.path.insert(0, {here!r})
    import worker_common as wc

    class Peer:
        def __init__(self, msg):
            os.write(1, b"Loading model: fake\\n")
            print("a Python print")
            if msg["robot"] == "talos":
                raise FileNotFoundError("no URDF\\nat all")
        def setup(self):
            return {{"nv": 3, "variables": 3, "equalities": 1, "inequalities": 2}}
        def reset(self):
            pass
        def step(self):
            sum(range(100))
        def converge(self, offset, steps):
            return float(offset[1]) * steps

    sys.exit(wc.main(Peer, []))
''')


@pytest.fixture
def fake(tmp_path):
    script = tmp_path / "fake_worker.py"
    script.write_text(FAKE)
    peer = PeerProcess("placo", sys.executable, timeout=10, script=script)
    yield peer
    peer.close()


def test_round_trip_against_a_fake_worker(fake):
    q0 = np.arange(27.0)
    info = fake.setup("hoap1", {"mjcf": "/x/hoap1.xml"}, q0, [f"j{i}" for i in range(20)], dt=0.002,
                      base_placement=np.array([0, 0, 0.3, 0, 0, 0, 1.0]), torso_frame="waist")
    assert (info["nv"], info["variables"], info["equalities"], info["inequalities"]) == (26, 26, 0, 40)
    sent = info["echo"]
    assert sent["cmd"] == "setup" and sent["robot"] == "hoap1" and sent["dt"] == 0.002
    assert sent["q0"] == q0.tolist() and len(sent["joint_names"]) == 20
    assert sent["paths"] == {"mjcf": "/x/hoap1.xml"} and sent["torso_frame"] == "waist"
    assert sent["base_placement"] == [0, 0, 0.3, 0, 0, 0, 1.0]
    ns = fake.time(300, 50)
    assert isinstance(ns, np.ndarray) and ns.shape == (50,) and ns[0] == 1000
    assert fake.converge((0.01, 0, 0), 200) == pytest.approx(0.01 + 2e-4)


def test_a_failed_command_is_one_clear_error_and_the_worker_goes_on(fake):
    with pytest.raises(PeerError, match="placo worker: 'fail' failed: no model at /nowhere"):
        fake.request({"cmd": "fail"})
    with pytest.raises(PeerError, match="5 durations for 6 steps"):
        fake.time(99, 6)
    assert fake.converge((0, 0, 0), 10) == pytest.approx(1e-5)


def test_a_worker_that_dies_or_hangs_or_prints_junk(tmp_path, fake):
    with pytest.raises(PeerError, match=r"died during 'die' \(code 3\): Segmentation fault \(pretend\)"):
        fake.request({"cmd": "die"})
    with pytest.raises(PeerError, match="has exited"):
        fake.time(1, 1)
    fake.close()
    fake.close()  # twice is fine
    script = tmp_path / "fake_worker.py"
    with PeerProcess("tsid", sys.executable, timeout=0.5, script=script) as slow:
        with pytest.raises(PeerError, match="no reply to 'sleep' within 0.5 s"):
            slow.request({"cmd": "sleep"})
    with PeerProcess("tsid", sys.executable, timeout=5, script=script) as junk:
        with pytest.raises(PeerError, match="not a JSON reply"):
            junk.request({"cmd": "garbage"})


def test_missing_venvs_say_what_to_run(tmp_path):
    assert find_peer_python("placo", tmp_path) is None
    assert find_peer_python("tsid", tmp_path) is None
    with pytest.raises(PeerError, match=r"tsid: no Python of the \.venv-tsid venv .*; run make bench-peers"):
        PeerProcess("tsid", find_peer_python("tsid", tmp_path))
    with pytest.raises(PeerError, match="run make bench-peers"):
        PeerProcess("placo", tmp_path / ".venv-placo" / "bin" / "python")
    exe = tmp_path / ".venv-placo" / "bin" / "python"
    exe.parent.mkdir(parents=True)
    exe.write_text("")
    assert find_peer_python("placo", tmp_path) == exe
    with pytest.raises(ValueError, match="peer kind"):
        find_peer_python("pink", tmp_path)


def test_the_worker_loop_keeps_stdout_for_replies(tmp_path):
    script = tmp_path / "fake_peer.py"
    script.write_text(FAKE_PEER.format(here=str(client.HERE)))
    with PeerProcess("placo", sys.executable, timeout=20, script=script) as peer:
        with pytest.raises(PeerError, match="'time' before a successful 'setup'"):
            peer.time(2, 3)
        with pytest.raises(PeerError, match="'setup' failed: FileNotFoundError: no URDF at all$"):
            peer.setup("talos", {}, [], [])
        info = peer.setup("hoap1", {}, [], [])
        assert info == {"ok": True, "nv": 3, "variables": 3, "equalities": 1, "inequalities": 2}
        assert peer._stderr_tail() == "a Python print"
        ns = peer.time(2, 4)
        assert ns.shape == (4,) and np.all(ns > 0)
        assert peer.converge((0, 0.5, 0), 4) == 2.0
        with pytest.raises(PeerError, match="unknown cmd 'nope'"):
            peer.request({"cmd": "nope"})
        proc = peer._proc
    assert proc.returncode == 0  # quit answered, the worker exited


def test_map_configuration_places_the_torso_where_viip_has_it():
    import pinocchio as pin
    sys.path.insert(0, str(client.HERE))
    try:
        import worker_common as wc
    finally:
        sys.path.remove(str(client.HERE))
    from viip.model.loading import load_robot
    model = load_robot("hoap1").model
    names = [model.names[j] for j in range(2, model.njoints)]
    rng = np.random.default_rng(1)
    q0 = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    fid = model.getFrameId("waist")
    target = pin.SE3ToXYZQUAT(data.oMf[fid])
    # another parser's model: the free joint at the MJCF body's position, joints in another order
    other = pin.buildModelFromMJCF(load_robot("hoap1").source)
    other.jointPlacements[1] = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.0, 0.0, 0.295]))
    perm = rng.permutation(len(names))
    q = wc.map_configuration(other, list(q0[:7]) + [q0[7 + i] for i in perm],
                             [names[i] for i in perm], "waist", target)
    d2 = other.createData()
    pin.framesForwardKinematics(other, d2, q)
    assert np.allclose(d2.oMf[other.getFrameId("waist")].homogeneous, data.oMf[fid].homogeneous, atol=1e-12)
    assert np.allclose(q[7:], q0[7:], atol=0)
    for side in ("l_sole_site", "r_sole_site"):
        assert np.allclose(d2.oMf[other.getFrameId(side)].translation, data.oMf[model.getFrameId(side)].translation,
                           atol=1e-12)
    with pytest.raises(ValueError, match="7 \\+ one per joint"):
        wc.map_configuration(other, q0[:-1], names)


# -- the real peers, when their venvs are built -----------------------------------------------------
ROBOT_CASES = {}


def _case(robot):
    from viip.bench import setups
    if robot not in ROBOT_CASES:
        ROBOT_CASES[robot] = {"hoap1": setups.setup_hoap1_stand, "talos": setups.setup_talos_stand}[robot]()
    return ROBOT_CASES[robot]


@pytest.mark.parametrize("robot", ["hoap1", "talos"])
@pytest.mark.parametrize("kind", ["placo", "tsid"])
def test_real_peer(kind, robot):
    from viip.bench import converge, remote
    py = find_peer_python(kind)
    if py is None:
        pytest.skip(f"{client.KINDS[kind][0]} not built (run make bench-peers)")
    case = _case(robot)
    if case is None:
        pytest.skip("Talos not installed (example-robot-data)")
    args, expect = remote.peer_problem(case)
    with PeerProcess(kind, py, timeout=120) as peer:
        info = peer.setup(**args)
        remote.check_same_robot(kind, robot, info, expect)
        assert info["nv"] == case.robot.model.nv
        assert info["variables"] >= info["nv"] and info["inequalities"] > 0
        ns = peer.time(2, 10)
        assert ns.shape == (10,) and np.all(ns > 0)
        assert peer.converge(converge.OFFSET, converge.STEPS) <= converge.TOL


def test_a_worker_on_another_robot_is_refused():
    """The same-problem check: a COM or a sole more than SAME_TOL from viip's is an error."""
    from viip.bench import remote
    expect = {"com": np.zeros(3), "feet": {"left": np.zeros(3), "right": np.ones(3)}}
    info = {"com": [0.0, 0.0, 0.0], "feet": {"left": [0.0, 0.0, 0.0], "right": [1.0, 1.0, 1.0 + 2e-6]}}
    with pytest.raises(PeerError, match="right sole differs from viip's by 2.00e-06 m"):
        remote.check_same_robot("placo", "hoap1", info, expect)
    info["feet"]["right"][2] = 1.0
    remote.check_same_robot("placo", "hoap1", info, expect)


def test_a_worker_that_fails_its_set_up_is_a_row_not_a_crash(monkeypatch):
    """viip bench goes on without a peer whose worker cannot be set up, and says why."""
    from viip.bench import remote, run

    def broken(kind, case, **kw):
        raise PeerError(f"{kind} worker has exited (code 1): ImportError: no placo")
    monkeypatch.setattr(remote, "find_peer_python", lambda kind, root=None: sys.executable)
    monkeypatch.setattr(run, "RemotePeer", broken)
    monkeypatch.setattr(run, "PEERS", {})
    missing = {}
    local, rem = run._setup_peers({"hoap1": object()}, missing)
    assert local == {} and rem == {}
    assert missing["placo (hoap1)"] == "failed to set up: placo worker has exited (code 1): ImportError: no placo"
    assert "tsid (hoap1)" in missing
