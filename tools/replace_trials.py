"""Replaces trials in a results file by reruns of the same trials.

    python3 tools/replace_trials.py results/table3-hsv.jsonl RERUNS.jsonl [MORE.jsonl ...]

A trial is (benchmark, method, configuration, garment, seed). Each record of the base file that a
rerun file holds again is replaced in place by the rerun (the last one, when several files hold
it); nothing else changes. The file is rewritten through a temporary file and a rename, so an
interrupted run leaves it as it was. Prints how many records were replaced.
"""
import json
import os
import sys


def key(record):
    return tuple(record.get(k) for k in ("benchmark", "method", "configuration", "garment", "seed"))


def main(base, reruns):
    newer = {}
    for path in reruns:
        with open(path) as f:
            for n, line in enumerate(f, 1):
                if line.strip():
                    try:
                        r = json.loads(line)
                    except json.JSONDecodeError as e:
                        sys.exit(f"error: {path}:{n}: not a JSON record: {e}")
                    newer[key(r)] = line if line.endswith("\n") else line + "\n"
    lines, replaced = [], 0
    with open(base) as f:
        for line in f:
            k = key(json.loads(line)) if line.strip() else None
            if k in newer:
                lines.append(newer.pop(k))
                replaced += 1
            else:
                lines.append(line)
    if newer:
        missing = ", ".join(" ".join(map(str, k)) for k in newer)
        sys.exit(f"error: {len(newer)} reruns are not trials of {base}: {missing}")
    tmp = base + ".tmp"
    with open(tmp, "w") as f:
        f.writelines(lines)
    os.replace(tmp, base)
    print(f"{base}: replaced {replaced} of {len(lines)} records")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2:])
