"""The long fuzz campaign: N seeded mutants of every kind of input file, with timeouts.

Run by hand (not by the test suite):

    python bench/fuzz_campaign.py                      # 10^5 mutants in all, ~1 h
    python bench/fuzz_campaign.py --count 2000         # a quick look
    python bench/fuzz_campaign.py --kinds fll,fis,fcl --count 30000 --seed 7
    python bench/fuzz_campaign.py --replay fll OUT/fll/traceback-ValueError-123.fll
    python bench/fuzz_campaign.py --properties         # property tests, campaign profile

Kinds: .fz models, scenario YAML, GA settings YAML, GA checkpoints (JSON), FLL, FIS, FCL.
Each mutant is a bundled example with one to four structured edits (tests/fuzz_support.py);
mutant K of kind X under --seed S is the same bytes on every machine. Each is read
in-process as the CLI reads it, in one worker process per kind (memory capped, per-input
SIGALRM watchdog; the parent kills a worker that stops answering and goes on after the
input it hung on). Per kind the report counts:

    error      refused with status 2 and a message (what bad input should get)
    accepted   read without complaint
    traceback  an exception escaped (type and place listed, reproducer saved)
    hang       no answer within --timeout seconds (reproducer saved)
    warned     a Python warning (NumPy's RuntimeWarning...) would reach stderr
    wrong line a positioned message quotes a source line other than the line it names
               (lines end at \\n, \\r\\n, \\r): "printer" when the quoted line is line N as
               str.splitlines counts, "position" when the line number itself is wrong

Reproducers (at most --keep per kind and finding) go to --out with a .txt beside each
holding the traceback or message and the replay command; --out/summary.json has the counts.
Target (issue 12): zero tracebacks, zero hangs, zero wrong lines.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import select
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import fuzz_support as fs  # noqa: E402 (needs the paths above)


def _where(exc: BaseException) -> str:
    """The innermost fuzzydsl frame an exception passed through: `module.py:line`."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__)
              if "/fuzzydsl/" in f.filename.replace(os.sep, "/")]
    if not frames:
        return "?"
    f = frames[-1]
    return f"{f.filename.replace(os.sep, '/').split('/fuzzydsl/')[-1]}:{f.lineno}"


class Saver:
    """Keeps at most `keep` reproducers per kind and finding."""

    def __init__(self, out: Path, keep: int) -> None:
        self.out = out
        self.keep = keep
        self.saved: collections.Counter[str] = collections.Counter()

    def save(self, kind: str, finding: str, index: int, data: bytes, note: str) -> str | None:
        key = f"{kind}/{finding}"
        if self.saved[key] >= self.keep:
            return None
        self.saved[key] += 1
        folder = self.out / kind
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{finding}-{index}{fs.SUFFIX[kind]}"
        path.write_bytes(data)
        replay = f"python bench/fuzz_campaign.py --replay {kind} {path}"
        path.with_suffix(path.suffix + ".txt").write_text(f"{note}\n\nreplay: {replay}\n")
        return str(path)


# ---- the worker: one kind, inputs start..stop, one JSON line per input -----------------


def worker(kind: str, start: int, stop: int, seed: int, timeout: float, out: Path,
           keep: int, memory_mb: int) -> None:
    import resource

    if memory_mb > 0:  # a runaway allocation is a MemoryError here, not a machine swapping
        limit = memory_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    work = fs.work_copy(out / f"work-{kind}")
    saver = Saver(out, keep)
    for index in range(start, stop):
        base, ops, data = fs.campaign_mutant(kind, seed, index)
        path = fs.write_mutant(work, base, data)
        record: dict[str, Any] = {"i": index}
        try:
            outcome = fs.run_target(kind, path, timeout=timeout)
        except fs.Hang:
            record["verdict"] = "hang"
            record["saved"] = saver.save(kind, "hang", index, data,
                                         f"no answer within {timeout} s\nseed: {base.name}, "
                                         f"edits: {ops}")
            print(json.dumps(record), flush=True)
            continue
        verdict = fs.verdict(outcome)
        record["verdict"] = verdict
        if verdict == "traceback":
            exc = outcome.exception
            name = type(exc).__name__ if exc is not None else "status"
            record["what"] = f"{name} at {_where(exc)}" if exc is not None else \
                f"status {outcome.status}: {outcome.stderr[:200]!r}"
            text = ("".join(traceback.format_exception(exc)) if exc is not None
                    else outcome.stderr)
            record["saved"] = saver.save(kind, f"traceback-{name}", index, data,
                                         f"{text}\nseed: {base.name}, edits: {ops}")
        if outcome.warnings:
            record["warning"] = outcome.warnings[0]
            record["saved_warning"] = saver.save(kind, "warning", index, data,
                                                 "\n".join(outcome.warnings)
                                                 + f"\nseed: {base.name}, edits: {ops}")
        wrong = fs.wrong_caret_lines(outcome.stderr, work)
        if wrong:
            record["wrong"] = wrong[0].cause
            w = wrong[0]
            record["saved_wrong"] = saver.save(
                kind, f"wrong-line-{w.cause}", index, data,
                f"{w.message}\n  shows {w.shown!r}\n  line  {w.actual!r}\n"
                f"seed: {base.name}, edits: {ops}")
        print(json.dumps(record), flush=True)


# ---- the parent: workers with a hard deadline, the tally ---------------------------------


def run_kind(kind: str, count: int, args: argparse.Namespace) -> dict[str, Any]:
    tally: collections.Counter[str] = collections.Counter()
    wrong: collections.Counter[str] = collections.Counter()
    findings: dict[str, dict[str, Any]] = {}
    saver = Saver(args.out, args.keep)
    index = 0
    hard = args.timeout * 2 + 15  # the watchdog did not fire: stuck in C, or killed
    while index < count:
        cmd = [sys.executable, __file__, "--worker", kind, "--start", str(index),
               "--stop", str(count), "--seed", str(args.seed), "--timeout", str(args.timeout),
               "--out", str(args.out), "--keep", str(args.keep),
               "--memory-mb", str(args.memory_mb)]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                cwd=ROOT)
        assert proc.stdout is not None
        buffer = b""
        last = time.monotonic()
        while True:
            ready, _, _ = select.select([proc.stdout], [], [], 1.0)
            if ready:
                chunk = os.read(proc.stdout.fileno(), 65536)
                if not chunk:
                    break
                buffer += chunk
                *lines, buffer = buffer.split(b"\n")
                for line in lines:
                    record = json.loads(line)
                    index = record["i"] + 1
                    last = time.monotonic()
                    _tally(record, tally, wrong, findings)
                if args.progress:
                    print(f"\r{kind}: {index}/{count}", end="", file=sys.stderr, flush=True)
            elif time.monotonic() - last > hard + (60 if index == 0 else 0):
                proc.kill()  # our own worker, by its handle
                break
        proc.wait()
        if index < count and (proc.returncode != 0 or time.monotonic() - last > hard):
            # The worker died or stalled on input `index`: that input is the finding.
            _base, ops, data = fs.campaign_mutant(kind, args.seed, index)
            stalled = proc.returncode in (-9, None) or time.monotonic() - last > hard
            finding = "hang" if stalled else f"killed-{proc.returncode}"
            record = {"i": index, "verdict": "hang" if stalled else "traceback",
                      "what": f"worker {finding}",
                      "saved": saver.save(kind, finding, index, data,
                                          f"worker {finding}; edits: {ops}")}
            _tally(record, tally, wrong, findings)
            index += 1
    if args.progress:
        print(file=sys.stderr)
    return {"count": count, "verdicts": dict(tally), "wrong_lines": dict(wrong),
            "findings": findings}


def _tally(record: dict[str, Any], tally: collections.Counter[str],
           wrong: collections.Counter[str], findings: dict[str, dict[str, Any]]) -> None:
    tally[record["verdict"]] += 1
    if "wrong" in record:
        wrong[record["wrong"]] += 1
    if record["verdict"] in ("traceback", "hang"):
        what = record.get("what", record["verdict"])
        entry = findings.setdefault(what, {"count": 0, "example": None})
        entry["count"] += 1
        entry["example"] = entry["example"] or record.get("saved")
    if "warning" in record:
        tally["warned"] += 1
        entry = findings.setdefault(f"warning {record['warning']}", {"count": 0, "example": None})
        entry["count"] += 1
        entry["example"] = entry["example"] or record.get("saved_warning")
    if "wrong" in record:
        key = f"wrong line ({record['wrong']})"
        entry = findings.setdefault(key, {"count": 0, "example": None})
        entry["count"] += 1
        entry["example"] = entry["example"] or record.get("saved_wrong")


def report(results: dict[str, dict[str, Any]], seconds: float) -> str:
    head = (f"{'kind':<11} {'mutants':>8} {'error':>8} {'accepted':>8} {'traceback':>9} "
            f"{'hang':>5} {'warned':>6} {'wrong line (printer/position)':>30}")
    lines = [head, "-" * len(head)]
    for kind, r in results.items():
        v, w = r["verdicts"], r["wrong_lines"]
        lines.append(f"{kind:<11} {r['count']:>8} {v.get('error', 0):>8} "
                     f"{v.get('accepted', 0):>8} {v.get('traceback', 0):>9} "
                     f"{v.get('hang', 0):>5} {v.get('warned', 0):>6} "
                     f"{w.get('printer', 0):>21}/{w.get('position', 0):<8}")
    lines.append(f"{sum(r['count'] for r in results.values())} mutants in {seconds:.0f} s")
    for kind, r in results.items():
        for what, entry in r["findings"].items():
            count = f"{entry['count']} x " if entry["count"] else ""
            lines.append(f"  {kind}: {count}{what}: {entry['example'] or '(not kept)'}")
    return "\n".join(lines)


def replay(kind: str, path: Path) -> int:
    """Read one file as the campaign does and show what happened."""
    outcome = fs.run_target(kind, path.resolve())
    sys.stderr.write(outcome.stderr)
    if outcome.exception is not None:
        traceback.print_exception(outcome.exception)
    for w in fs.wrong_caret_lines(outcome.stderr):
        print(f"wrong line ({w.cause}): {w.message}\n  shows {w.shown!r}\n  line  "
              f"{w.actual!r}", file=sys.stderr)
    print(f"verdict: {fs.verdict(outcome)}", file=sys.stderr)
    return 0 if fs.verdict(outcome) != "traceback" else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=100_000,
                   help="mutants in all, shared evenly by the kinds (default 100000)")
    p.add_argument("--kinds", default=",".join(fs.KINDS),
                   help=f"comma-separated, from {','.join(fs.KINDS)} (default all)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds per input (10)")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "fuzz",
                   help="reproducers and summary.json (default out/fuzz)")
    p.add_argument("--keep", type=int, default=5, help="reproducers per kind and finding")
    p.add_argument("--memory-mb", type=int, default=3072, help="worker memory cap (MB)")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.add_argument("--replay", nargs=2, metavar=("KIND", "FILE"))
    p.add_argument("--properties", action="store_true",
                   help="run the property tests with the hypothesis campaign profile instead")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    p.add_argument("--start", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--stop", type=int, default=0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        worker(args.worker, args.start, args.stop, args.seed, args.timeout, args.out,
               args.keep, args.memory_mb)
        return 0
    if args.replay:
        return replay(args.replay[0], Path(args.replay[1]))
    if args.properties:
        return subprocess.call([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q",
                                "--hypothesis-profile", "campaign", "tests/test_fuzz_files.py",
                                "tests/test_properties.py"], cwd=ROOT)
    kinds = [k for k in args.kinds.split(",") if k]
    unknown = [k for k in kinds if k not in fs.KINDS]
    if unknown or not kinds or args.count < len(kinds):
        p.error(f"--kinds from {','.join(fs.KINDS)}, and --count at least one per kind")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    results = {kind: run_kind(kind, args.count // len(kinds), args) for kind in kinds}
    seconds = time.monotonic() - started
    (args.out / "summary.json").write_text(json.dumps(
        {"seed": args.seed, "timeout": args.timeout, "seconds": round(seconds),
         "kinds": results}, indent=2) + "\n")
    print(report(results, seconds))
    bad = sum(r["verdicts"].get("traceback", 0) + r["verdicts"].get("hang", 0)
              + r["verdicts"].get("warned", 0)
              + sum(r["wrong_lines"].values()) for r in results.values())
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
