"""Writes the fuzz seed corpus (tests/fuzz/corpus/<harness>/): valid encodings of each message type,
including a realistic robot state, so mutations start from bytes that decode.
    python tests/fuzz/make_corpus.py   (needs `make` to have generated build/gen/lcm/python)"""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
from ffm.lcmtypes import episode_event_t, joint_command_t, robot_state_t, runtime_event_t, runtime_health_t  # noqa: E402


def state(seq, **kw):
    m = robot_state_t()
    m.seq, m.sim_time = seq, 0.025 * seq
    m.ee_pos, m.ee_quat = [0.0, 0.0, 2.675], [1.0, 0.0, 0.0, 0.0]
    m.base_quat = [1.0, 0.0, 0.0, 0.0]
    m.target_pos, m.target_quat = [0.8, 0.0, 1.6], [0.7071067811865476, 0.0, 0.7071067811865476, 0.0]
    m.obstacle_pos = [1.5, 0.0, 1.0]
    for k, v in kw.items():
        setattr(m, k, v)
    return m.encode()


def main():
    seeds = {
        "robot_state_t": [state(0), state(7, joint_vel=[0.1, -0.2, 0.3, -0.4, 0.5, -0.6]), robot_state_t().encode()],
        "joint_command_t": [joint_command_t().encode()],
        "runtime_health_t": [runtime_health_t().encode()],
        "episode_event_t": [episode_event_t().encode()],
        "runtime_event_t": [],
    }
    ev = runtime_event_t()
    ev.text = list(b"NOMINAL -> SAFE: no fresh state".ljust(96, b"\0"))
    seeds["runtime_event_t"].append(ev.encode())
    seeds["runtime_input"] = seeds["robot_state_t"]
    for name, blobs in seeds.items():
        d = HERE / "corpus" / name
        d.mkdir(parents=True, exist_ok=True)
        for i, b in enumerate(blobs):
            (d / f"seed{i}.bin").write_bytes(b)
    print(f"wrote {sum(len(b) for b in seeds.values())} seeds to {HERE / 'corpus'}")


if __name__ == "__main__":
    main()
