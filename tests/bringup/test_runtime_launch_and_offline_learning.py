"""`rtl launch runtime` (teacher, coordinator with its own log, student) then `rtl learn --from BAG`."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

from rtl_bringup.bag import info
from rtl_bringup.offline import transitions_from_bag
from rtl_bringup.runtime_learning import LearningStudent
from rtl_common.dds import confined_env
from rtl_locomotion.student.checkpoint import read_checkpoint
from rtl_locomotion.student.replay_buffer import SOURCE_STUDENT, SOURCE_TEACHER


def _cli(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rtl_bringup.cli", *args], env=confined_env(), text=True,
                          capture_output=True, timeout=timeout, stdin=subprocess.DEVNULL)


def test_runtime_run_is_recorded_and_learned_from_offline(tmp_path: Path) -> None:
    start = LearningStudent()
    start.fit_physics_prior(4000, epochs=20)
    ckpt = start.save(tmp_path / "start.pt")
    profile = (Path(__file__).resolve().parents[2] / "ros2_ws/src/rtl_bringup/rtl_bringup/config/profiles"
               / "runtime.yaml").read_text().replace("module: rtl_locomotion.student_node",
                                                     f"module: rtl_locomotion.student_node\n    params:\n"
                                                     f"      checkpoint: '{ckpt}'")
    (tmp_path / "p.yaml").write_text(profile)
    # the running start (the profile starts paused): 4 s standing before arming give teacher transitions too
    run = _cli("launch", str(tmp_path / "p.yaml"), "--world", "flat", "--duration", "6", "--start", "running",
               "--output-dir", str(tmp_path / "runs"))
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    bags = sorted(p for p in (tmp_path / "runs").iterdir() if p.is_dir())
    rec = [p for p in bags if not p.name.endswith(("-coordinator", "-student"))]
    own = [p for p in bags if p.name.endswith("-coordinator")]
    assert len(rec) == 1 and len(own) == 1, bags           # the recorder's bag and the coordinator's own log
    topics = set(info(own[0])["topics"])
    assert {"/locomotion/status", "/locomotion/action", "/locomotion/transitions"} <= topics
    _check_live_transitions(own[0], startup_gap=0)
    # the recorder may match the status writer a few ticks after the first decisions (discovery)
    _check_live_transitions(rec[0], startup_gap=5)
    # the learning student saved what it collected beside them at shutdown
    learned = read_checkpoint(tmp_path / "runs" / (rec[0].name + "-student") / "student.pt")
    assert learned["counts"]["env_steps"] > 200 and learned["extra"]["learned_on"] == "robot"

    tr = transitions_from_bag(rec[0], start.reward)
    assert len(tr) > 200                                    # 4 s disarmed + 6 s walking at 50 Hz
    assert (tr.source == SOURCE_STUDENT).any() and (tr.source == SOURCE_TEACHER).any()
    assert np.all(np.isfinite(tr.reward)) and np.all(np.abs(tr.action[:, :3]) <= 10.0)

    out = tmp_path / "offline.pt"
    learn = _cli("learn", "--from", str(rec[0]), "--checkpoint", str(ckpt), "--out", str(out), "--updates", "300")
    assert learn.returncode == 0, learn.stderr[-3000:]
    before, after = (float(x) for x in
                     learn.stdout.split("critic loss on the bags' transitions: ")[1].split(";")[0].split(" -> "))
    assert after < before, learn.stdout
    a, b = read_checkpoint(ckpt)["agent"], read_checkpoint(out)["agent"]
    changed = [k for k in a["critics"] if not torch.equal(a["critics"][k], b["critics"][k])]
    assert changed, "offline learning changed the critic"
    assert read_checkpoint(out)["extra"]["transitions"] == len(tr)


def _check_live_transitions(bag: Path, startup_gap: int) -> None:
    """The coordinator's /locomotion/transitions against its own decisions in the same bag; at most
    ``startup_gap`` transitions before the bag's first decision go unchecked (and none later)."""
    from rclpy.serialization import deserialize_message

    from rtl_bringup.bag import iter_messages, message_class
    from rtl_common.ros_convert import accel_to_array, seconds_of

    status, trans = {}, []
    for topic, type_name, data, _ in iter_messages(bag, topics=("/locomotion/status", "/locomotion/transitions")):
        msg = deserialize_message(data, message_class(type_name))
        if topic == "/locomotion/status":
            status[round(seconds_of(msg.header.stamp), 3)] = msg
        else:
            trans.append(msg)
    trans.sort(key=lambda m: seconds_of(m.header.stamp))
    have = {round(seconds_of(m.header.stamp), 3) for m in trans}
    missing = sorted(set(status) - have)
    assert len(trans) > 200 and len(trans) >= len(status) - 3, (len(trans), len(status), min(status), max(status),
                                                                min(have), max(have), missing[:40])
    early = sum(1 for m in trans if round(seconds_of(m.header.stamp), 3) < min(status))
    assert early <= startup_gap, (early, min(status))
    for i, m in enumerate(trans):
        if i < early:                                            # sorted by stamp: the early ones come first
            continue
        st = status[round(seconds_of(m.header.stamp), 3)]        # the decision of o's tick
        assert np.allclose(m.action, accel_to_array(st.applied_action), atol=1e-9)
        assert m.source == (SOURCE_STUDENT if st.mode == "student" else SOURCE_TEACHER)
        assert np.isfinite(m.reward) and np.all(np.isfinite(m.obs)) and len(m.obs) == 12
        if i + 1 < len(trans):
            assert np.allclose(m.next_obs, trans[i + 1].obs)      # one chain: o' is the next transition's o
    sources = {m.source for m in trans}
    assert sources == {SOURCE_STUDENT, SOURCE_TEACHER}, sources


def test_learn_rejects_bad_bags_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    res = _cli("learn", "--from", str(tmp_path / "empty"), "--out", str(tmp_path / "x.pt"), "--checkpoint", "")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert len([line for line in res.stderr.splitlines() if line.startswith("rtl learn:")]) == 1
