#!/usr/bin/env python3
"""Read a Multicon .rrd back with Rerun's own reader (rerun-sdk 0.36.3), for tests/tests/e2e/rerun.rs.

  rrd.py dump FILE                  every entity's rows as JSON (recording and blueprint)
  rrd.py segments FILE...           the segments of one recording: each one's recording id and
                                    entities, and every entity's rows over all of them
  rrd.py python-control FILE PATH   the transfer function logged at PATH, every time it was
                                    logged, against python-control: worst relative differences

Timelines become "time" (seconds), "tick" and "wall_time" (ns); components keep their names
("Scalars:scalars", "magnitude_db", ...) with one list of values per row.
"""

import json
import math
import sys

try:
    import rerun
    import rerun.experimental as rx
except ImportError:
    sys.exit("rerun-sdk is missing: pip install rerun-sdk==0.36.3")

WANTED = "0.36.3"
if rerun.__version__ != WANTED:
    sys.exit(f"rerun-sdk {rerun.__version__} is installed, the tests need {WANTED}: pip install rerun-sdk=={WANTED}")


def column(batch, field):
    array = batch.column(field.name)
    kind = field.metadata.get(b"rerun:kind", b"").decode()
    if kind == "index" and str(array.type).startswith("duration"):
        return [None if v is None else v / 1e9 for v in array.cast("int64").to_pylist()]
    if kind == "index" and str(array.type).startswith("timestamp"):
        return array.cast("int64").to_pylist()
    return array.to_pylist()


def entities(reader, store):
    """path -> {"static": {component: values}, "rows": [{timeline or component: value}]}"""
    out = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        path = batch.schema.metadata[b"rerun:entity_path"].decode()
        entity = out.setdefault(path, {"static": {}, "rows": []})
        fields = [f for f in batch.schema if f.metadata.get(b"rerun:kind", b"").decode() in ("index", "data")]
        columns = {f.name: column(batch, f) for f in fields}
        static = not any(f.metadata.get(b"rerun:kind") == b"index" for f in fields)
        for i in range(batch.num_rows):
            row = {name: values[i] for name, values in columns.items()}
            if static:
                entity["static"].update({k: v for k, v in row.items() if v is not None})
            else:
                entity["rows"].append(row)
    for entity in out.values():
        entity["rows"].sort(key=lambda r: (r.get("time") or 0, r.get("tick") or 0))
    return out


def finite_or_text(value):
    """JSON has no infinities (a limit parameter may be one): those become "inf", "-inf", "nan"."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, list):
        return [finite_or_text(v) for v in value]
    if isinstance(value, dict):
        return {k: finite_or_text(v) for k, v in value.items()}
    return value


def dump(path):
    reader = rx.RrdReader(path)
    recordings, blueprints = reader.recordings(), reader.blueprints()
    result = {
        "recordings": len(recordings),
        "entities": entities(reader, recordings[0]),
        "blueprint": entities(reader, blueprints[0]) if blueprints else {},
    }
    json.dump(finite_or_text(result), sys.stdout)


def segments(paths):
    merged = {}
    each = []
    for path in paths:
        reader = rx.RrdReader(path)
        recordings, blueprints = reader.recordings(), reader.blueprints()
        found = entities(reader, recordings[0])
        each.append({
            "path": path,
            "recording_ids": [r.recording_id for r in recordings],
            "blueprints": len(blueprints),
            "entities": sorted(found),
            "static": {p: e["static"] for p, e in found.items() if e["static"]},
            "rows": {p: len(e["rows"]) for p, e in found.items()},
        })
        for p, e in found.items():
            entity = merged.setdefault(p, {"static": {}, "rows": []})
            entity["static"].update(e["static"])
            entity["rows"].extend(e["rows"])
    for entity in merged.values():
        entity["rows"].sort(key=lambda r: (r.get("time") or 0, r.get("tick") or 0))
    json.dump(finite_or_text({"segments": each, "entities": merged}), sys.stdout)


def python_control(path, entity):
    try:
        import control
        import numpy as np
    except ImportError:
        sys.exit("python-control is missing: pip install control")

    rows = entities(rx.RrdReader(path), None)

    def at(sub):
        return {r["time"]: r for r in rows[entity + sub]["rows"]}

    coefficients, bode, pz = at(""), at("/bode"), at("/pole_zero")
    worst = {"magnitude": 0.0, "phase": 0.0, "poles": 0.0, "zeros": 0.0, "compared": 0, "points": 0}
    for time, row in sorted(coefficients.items()):
        num, den, ts = row["num"], row["den"], row["sample_time"][0]
        # z^p N(z^-1) and z^p D(z^-1): the same coefficients read in descending powers of z.
        p = max(len(num), len(den))
        sys_ = control.tf(num + [0.0] * (p - len(num)), den + [0.0] * (p - len(den)), ts)
        omega = np.array(bode[time]["frequency_rad_s"])
        response = control.frequency_response(sys_, omega)
        magnitude = np.asarray(response.magnitude).ravel()
        phase = np.degrees(np.asarray(response.phase).ravel())
        logged_magnitude = 10 ** (np.array(bode[time]["magnitude_db"]) / 20)
        worst["magnitude"] = max(worst["magnitude"], float(np.max(np.abs(logged_magnitude - magnitude) / magnitude)))
        # python-control's phase is the principal value: compare modulo 360 degrees.
        d = np.array(bode[time]["phase_deg"]) - phase
        d = d - 360 * np.round(d / 360)
        worst["phase"] = max(worst["phase"], float(np.max(np.abs(d) / np.maximum(np.abs(phase), 1.0))))
        for kind, reference in (("poles", control.poles(sys_)), ("zeros", control.zeros(sys_))):
            logged = np.array(pz[time][kind + "_re"]) + 1j * np.array(pz[time][kind + "_im"])
            if len(logged) != len(reference):
                sys.exit(f"{entity} at t = {time}: {len(logged)} {kind} logged, python-control finds {len(reference)}")
            for z in reference:
                gap = np.min(np.abs(logged - z)) / max(abs(z), 1.0) if len(logged) else 0.0
                worst[kind] = max(worst[kind], float(gap))
        worst["compared"] += 1
        worst["points"] += len(omega)
    json.dump(worst, sys.stdout)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "dump":
        dump(sys.argv[2])
    elif len(sys.argv) >= 3 and sys.argv[1] == "segments":
        segments(sys.argv[2:])
    elif len(sys.argv) == 4 and sys.argv[1] == "python-control":
        python_control(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
