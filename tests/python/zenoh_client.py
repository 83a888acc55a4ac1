"""Reads and writes a running Multicon host's values from Python over Zenoh (eclipse-zenoh).

Run by tests/tests/e2e/zenoh_python.rs against a host running the config it writes:
    python3 zenoh_client.py --connect tcp/127.0.0.1:PORT --system pytest --host pyhost
Exit status 0 when every check passed; each failed check raises with what was seen.
"""

import argparse
import json
import sys
import time

try:
    import zenoh
except ImportError:
    sys.exit("eclipse-zenoh is missing: pip install eclipse-zenoh==1.10.2")

import multicon_wire as wire


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--system", required=True)
    parser.add_argument("--host", required=True)
    args = parser.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    base = f"multicon/{args.system}"
    checks = 0

    with zenoh.open(conf) as session:

        def get(name):
            """The host's current value of a variable, decoded."""
            for reply in session.get(f"{base}/{name}", timeout=5.0):
                if reply.ok is not None:
                    return wire.decode(reply.ok.payload.to_bytes())
            raise AssertionError(f"no reply for {base}/{name}")

        def wait_for(name, want, timeout=10.0):
            deadline = time.time() + timeout
            while time.time() < deadline:
                value = get(name)
                if value["data"] == want:
                    return value
                time.sleep(0.05)
            raise AssertionError(f"{name} = {get(name)['data']}, expected {want}")

        # Values the host writes, with their shapes, times and periods.
        y = get("y")
        assert y["kind"] == "scalar" and y["quality"] == "good", y
        assert abs(time.time_ns() - y["time_ns"]) < 5e9, y
        assert y["period"] == 0.05, y
        model = get("plant.model")
        assert model["kind"] == "transfer function" and model["dims"] == (2, 2), model
        assert model["data"][:4] == [0.0, 0.1, 1.0, -0.9], model
        assert model["data"][4] == 0.05, "the model's sample time is the loop period"
        num = get("plant.num")
        assert num["kind"] == "vector" and num["data"] == [0.0, 0.1], num
        mode = get("main.mode")
        assert mode["kind"] == "flag" and mode["data"] == [1.0], mode
        checks += 4

        # Values written from Python enter the host's pool; the loop uses them in its next tick.
        session.put(f"{base}/sp", wire.encode("scalar", [2.5]))
        wait_for("sp_copy", [2.5])
        session.put(f"{base}/gains", wire.encode("matrix", [1.0, 2.0, 3.0, 4.0], dims=(2, 2)))
        gains = wait_for("gains", [1.0, 2.0, 3.0, 4.0])
        assert gains["kind"] == "matrix" and gains["dims"] == (2, 2), gains
        session.put(f"{base}/enable", wire.encode("flag", [1.0]))
        wait_for("enable", [1.0])
        session.put(f"{base}/weights", wire.encode("vector", [0.5, 0.25, 0.125]))
        wait_for("weights", [0.5, 0.25, 0.125])
        session.put(f"{base}/filter", wire.encode("transfer function", [0.2, 1.0, -0.8, 0.05], dims=(1, 2)))
        wait_for("filter", [0.2, 1.0, -0.8, 0.05])
        checks += 5

        # Bad input is refused by the host (it logs why) and changes nothing.
        session.put(f"{base}/sp", b"not a value")
        session.put(f"{base}/sp", wire.encode("vector", [1.0, 2.0]))
        time.sleep(0.3)
        assert get("sp")["data"] == [2.5], "a bad payload must not change sp"
        assert get("sp_copy")["data"] == [2.5]
        checks += 1

        # Live values: every published key decodes.
        sub = session.declare_subscriber(f"{base}/**")
        wanted = {f"{base}/{key}" for key in ["y", "sp_copy", "main.mode", "plant.model"]}
        seen = {}
        deadline = time.time() + 5.0
        while time.time() < deadline and not wanted <= seen.keys():
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.01)
                continue
            seen[str(sample.key_expr)] = wire.decode(sample.payload.to_bytes())
        assert wanted <= seen.keys(), sorted(seen)
        sub.undeclare()
        checks += 1

        # The command protocol is JSON over a query: list the host's variables.
        request = json.dumps({"v": 1, "cmd": "ls"})
        replies = list(session.get(f"{base}/@cmd/{args.host}", payload=request, timeout=5.0))
        answer = json.loads(replies[0].ok.payload.to_bytes())
        assert answer["ok"], answer
        names = {v["name"]: v for v in answer["variables"]}
        assert names["y"]["writer"] == "output plant.y" and names["y"]["type"] == "scalar", names["y"]
        assert names["gains"]["type"] == "matrix[2x2]", names["gains"]
        checks += 1

    print(f"python client: {checks} checks passed")


if __name__ == "__main__":
    main()
