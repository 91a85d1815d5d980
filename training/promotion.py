"""The promotion check of a teacher checkpoint: the evaluation suite, then a table against another.

    python -m training.promotion --policy COPY_OF_LAST.pt --tag 61000 [--against 52380]
        [--dir runs/teacher2] [--against-dir DIR] [--groups goal32,tunnel] [--compare-only]

Runs in DIR, with `training/evaluate.py` (deterministic policy, 8 envs at a time) and
`training.gait`, the groups that runs/teacher2 promotes teacher.pt by:

    eval_TAG_goal32            rough, slope, stairs at d = 0.5, 32 episodes
    eval_TAG_goal32_seed1123   the same on fresh episodes (--seed 1123)
    eval_TAG_tunnel            tunnel at d = 0.333, 0.444, 0.5, 16 episodes
    eval_TAG_parkour           stepping stones, barrier, gap at d = 0.111, 0.222, 16 episodes
    eval_TAG_grid              the checkpoint's kinds at d = 0, 0.5, 1, 16 episodes (flat's
                               three cells are the same 16 episodes, and the d = 0.5 cells of
                               rough, slope, stairs and the tunnel are episodes of goal32 and
                               tunnel too: one episode can move two groups)
    gait_TAG                   flat ground, 8 episodes (not a group: printed beside)

each as evaluate.py writes them (.json, .md, _episodes.jsonl). A group whose .json is already
there is not run again, so an interrupted check goes on where it stopped; a file of another
iteration, or one written on other env code (training/provenance.py), is an error instead of a
result. Then it prints, per group, the summed success of TAG and of AGAINST (read from the same
files of that tag), the episodes TAG won and lost against AGAINST's same episodes (where both
files pair all of a group's episodes by round and env, from 2026-12-25, and every pair's draws
of randomization agree), and whether TAG is even or better in every group: the rule for
promoting it.
Both tags' groups must have run with the same settings (seed, envs, stochastic, overrides) and,
where the files record it (from 2026-12-25), on the same env code, docstrings and comments
aside: evaluations under other episode rules are not comparable (`--allow-code-change` prints
the table anyway); where a file does not record it, a note below the table says so. The sums
are taken from the episode records by the present success definition (group_success).
`--compare-only` reads both tags' files and runs nothing. Evaluate a copy of last.pt, not the
file a running training rewrites. A student checkpoint (training/train_student.py) runs the same
groups on the same episodes: with `--dir
runs/student1 --against-dir runs/teacher2 --against 75300u` the table is the student against its
teacher, episode by episode (its gait has no mirror error). `--groups` runs and compares only
the groups it names.
"""
from __future__ import annotations

import argparse
import contextlib
import json
from pathlib import Path

from training.provenance import code_version, same_code

SETTINGS = ("seed", "num_envs", "stochastic", "overrides")  # must match between compared tags
# An episode's randomization (evaluate.EPISODE_FIELDS): two records of one episode share it.
EPISODE_DRAWS = ("friction", "motor_strength", "latency", "added_mass")

# (group, evaluate.py arguments); every group runs 8 envs at a time.
SUITE: list[tuple[str, list[str]]] = [
    ("goal32", ["--kinds", "rough,slope,stairs", "--difficulties", "0.5", "--episodes", "32"]),
    ("goal32_seed1123", ["--kinds", "rough,slope,stairs", "--difficulties", "0.5",
                         "--episodes", "32", "--seed", "1123"]),
    ("tunnel", ["--kinds", "tunnel", "--difficulties", "0.333,0.444,0.5", "--episodes", "16"]),
    ("parkour", ["--kinds", "stepping_stones,barrier,gap", "--difficulties", "0.111,0.222",
                 "--episodes", "16"]),
    ("grid", ["--difficulties", "0,0.5,1", "--episodes", "16"]),
]
GAIT_ARGS = ["--kind", "flat"]


def _write_stdout_of(fn, argv: list[str], path: Path) -> None:
    """fn(argv) with its stdout going to `path` (written under a temporary name, then moved)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f, contextlib.redirect_stdout(f):
        fn(argv)
    tmp.replace(path)


def run_suite(policy: Path, tag: str, out_dir: Path, suite=SUITE, gait_args=GAIT_ARGS,
              num_envs: int = 8) -> None:
    """Every group of `suite` (and the gait, unless gait_args is None) not yet in out_dir, as
    evaluate.py and gait.py write them."""
    from training import evaluate, gait
    from training.checkpoint import load_checkpoint
    out_dir.mkdir(parents=True, exist_ok=True)
    payload = load_checkpoint(policy, ("teacher", "student"))
    iteration, code = payload["iteration"], code_version()
    for group, args in suite:
        stem = out_dir / f"eval_{tag}_{group}"
        if _reusable(stem.with_suffix(".json"), iteration, code):
            continue
        print(f"promotion: {group}", flush=True)
        _write_stdout_of(evaluate.main, ["--policy", str(policy), *args, "--num-envs",
                                         str(num_envs), "--out", str(stem) + ".json",
                                         "--episodes-out", str(stem) + "_episodes.jsonl"],
                         stem.with_suffix(".md"))
    gait_json = out_dir / f"gait_{tag}.json"
    if gait_args is None:
        return
    if not _reusable(gait_json, iteration, code):
        print("promotion: gait", flush=True)
        _write_stdout_of(gait.main, ["--policy", str(policy), *gait_args, "--out",
                                     str(gait_json)], out_dir / f"gait_{tag}.md")


def _reusable(path: Path, iteration: int, code: dict) -> bool:
    """Whether `path` holds this check's result already (False: not there); a result of another
    iteration or of other env code is an error (SystemExit), one whose code is unknown is taken
    with a note."""
    if not path.is_file():
        return False
    try:
        written = json.loads(path.read_text())
    except json.JSONDecodeError:
        raise SystemExit(f"promotion.py: error: {path.name} is not valid JSON (a write cut "
                         "short?): remove it to run that group again") from None
    if written.get("iteration") != iteration:
        raise SystemExit(f"promotion.py: error: {path.name} holds iteration "
                         f"{written.get('iteration')}, not the policy's {iteration}: use "
                         "another --tag or move the tag's files away")
    same = same_code(written.get("code"), code)
    if same is False:
        raise SystemExit(f"promotion.py: error: {path.name} was written on other env code "
                         f"(commit {written['code']['commit'][:10]}): use another --tag")
    if same is None:
        print(f"promotion: note: {path.name} kept, its env code not recorded", flush=True)
    return True


def group_success(out_dir: Path, tag: str, group: str) -> tuple[float, int]:
    """(summed success over the group's cells, number of cells), from the group's episode
    records (_episodes.jsonl) by the present definition: the episode ran to its time limit and
    ended within success_radius. Files written before 2026-12-20 also counted a fall next to
    the target; their .json keeps the success as written then."""
    path = out_dir / f"eval_{tag}_{group}.json"
    episodes = out_dir / f"eval_{tag}_{group}_episodes.jsonl"
    for p in (path, episodes):
        if not p.is_file():
            raise FileNotFoundError(f"no {p.name} in {out_dir} (run the check for tag {tag} "
                                    "first)")
    cells: dict[tuple[str, float], list[bool]] = {}
    for line in episodes.read_text().splitlines():
        r = json.loads(line)
        cells.setdefault((r["kind"], round(r["difficulty"], 9)), []).append(
            bool(r["success"]) and r["ended"] == "time_out")
    written = {(r["kind"], round(r["difficulty"], 9)): r["episodes"]
               for r in json.loads(path.read_text())["results"]}
    if {k: len(v) for k, v in cells.items()} != written:
        raise ValueError(f"{episodes.name} does not hold the episodes of {path.name}")
    return sum(sum(v) / len(v) for v in cells.values()), len(cells)


def paired_episodes(out_dir: Path, tag: str, against: str, group: str,
                    against_dir: Path | None = None) -> tuple[int, int] | None:
    """(episodes where `tag` succeeded and `against` did not, and the reverse), pairing the
    group's episodes by cell, round and env; None if either file's records carry no round and
    env (written before 2026-12-25) or they are not the same episodes. `against`'s files are
    in against_dir (default: out_dir)."""
    def outcomes(t, where):
        path = where / f"eval_{t}_{group}_episodes.jsonl"
        rows = [json.loads(line) for line in path.read_text().splitlines()]
        if not rows or any("round" not in r or "env" not in r for r in rows):
            return None
        # (with the episode's draws, which the same episodes share)
        return {(r["kind"], round(r["difficulty"], 9), r["round"], r["env"]):
                (bool(r["success"]) and r["ended"] == "time_out",
                 tuple(r.get(f) for f in EPISODE_DRAWS)) for r in rows}
    a, b = outcomes(tag, out_dir), outcomes(against, against_dir or out_dir)
    if a is None or b is None or a.keys() != b.keys() or any(
            a[k][1] != b[k][1] for k in a):
        return None
    return (sum(a[k][0] and not b[k][0] for k in a), sum(b[k][0] and not a[k][0] for k in a))


def compare(out_dir: Path, tag: str, against: str, suite=SUITE,
            allow_code_change: bool = False, against_dir: Path | None = None) -> tuple[str, bool]:
    """A markdown table of the groups' summed successes, and whether `tag` is even or better
    than `against` in every group. ValueError if a group ran with other settings, or on other
    env code (unless allow_code_change); groups whose code is not recorded get a note.
    `against`'s files are in against_dir (default: out_dir)."""
    against_dir = against_dir or out_dir
    sides = ((tag, out_dir), (against, against_dir))
    lines = [f"| group (cells) | {tag} | {against} | episodes {tag} won / lost |",
             "|---|---|---|---|"]
    notes = []
    even_or_better = True
    for group, _ in suite:
        a, n = group_success(out_dir, tag, group)
        b, m = group_success(against_dir, against, group)
        if n != m:
            raise ValueError(f"group {group}: {tag} has {n} cells, {against} {m}")
        ja, jb = (json.loads((where / f"eval_{t}_{group}.json").read_text())
                  for t, where in sides)
        for key in SETTINGS:
            if ja.get(key) != jb.get(key):
                raise ValueError(f"group {group}: {tag} ran with {key} {ja.get(key)!r}, "
                                 f"{against} with {jb.get(key)!r}")
        same = same_code(ja.get("code"), jb.get("code"))
        if same is False and not allow_code_change:
            raise ValueError(f"group {group}: {tag} and {against} ran on other env code "
                             f"(commits {ja['code']['commit'][:10]}, "
                             f"{jb['code']['commit'][:10]}): evaluate {against}'s checkpoint "
                             "again under a new tag (or --allow-code-change)")
        if not same:
            notes.append(group)
        even_or_better &= a >= b - 1e-9
        pairs = paired_episodes(out_dir, tag, against, group, against_dir)
        won_lost = "--" if pairs is None else f"{pairs[0]} / {pairs[1]}"
        lines.append(f"| {group} ({n}) | {a:.2f} | {b:.2f} | {won_lost} |")
    gaits = []
    for t, where in sides:
        path = where / f"gait_{t}.json"
        if path.is_file():
            g = json.loads(path.read_text())
            mirror = "--" if g["mirror_error"] is None else f"{g['mirror_error']:.2f}"
            gaits.append(f"{g['forward_speed']:.2f} m/s, roll {g['roll_mean']:+.2f}, mirror "
                         f"error {mirror}")
        else:
            gaits.append("--")
    lines.append(f"| gait on flat | {gaits[0]} | {gaits[1]} | |")
    if notes:
        lines.append(f"\nnote: the groups {', '.join(notes)} are not known to have run on the "
                     "same env code (not recorded, or other code allowed)")
    return "\n".join(lines), even_or_better


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=None, help="checkpoint to evaluate")
    ap.add_argument("--tag", required=True, help="name of its outputs (eval_TAG_*)")
    ap.add_argument("--against", default=None, help="tag of the outputs to compare with")
    ap.add_argument("--dir", type=Path, default=Path("runs/teacher2"),
                    help="where the outputs are written and read")
    ap.add_argument("--against-dir", type=Path, default=None,
                    help="where the --against tag's outputs are (default: --dir)")
    ap.add_argument("--groups", default=None,
                    help=f"comma list of the groups to run and compare (default: all of "
                    f"{', '.join(g for g, _ in SUITE)})")
    ap.add_argument("--compare-only", action="store_true", help="run nothing, only compare")
    ap.add_argument("--allow-code-change", action="store_true",
                    help="compare groups that ran on other env code (with a note)")
    args = ap.parse_args(argv)
    suite = SUITE
    if args.groups is not None:
        names = args.groups.split(",")
        unknown = [g for g in names if g not in dict(SUITE)]
        if unknown:
            raise SystemExit(f"promotion.py: error: unknown group(s) {', '.join(unknown)}; "
                             f"known: {', '.join(g for g, _ in SUITE)}")
        suite = [(g, a) for g, a in SUITE if g in names]
    if not args.compare_only:
        if args.policy is None:
            raise SystemExit("promotion.py: error: --policy is needed unless --compare-only")
        if not args.policy.is_file():
            raise SystemExit(f"promotion.py: error: policy file {args.policy} does not exist")
        run_suite(args.policy, args.tag, args.dir, suite=suite)
    if args.against is not None:
        try:
            table, ok = compare(args.dir, args.tag, args.against, suite=suite,
                                allow_code_change=args.allow_code_change,
                                against_dir=args.against_dir)
        except (FileNotFoundError, ValueError) as e:
            raise SystemExit(f"promotion.py: error: {e}")
        print(table)
        print(f"{args.tag} is {'even or better' if ok else 'NOT even or better'} than "
              f"{args.against} in every group")
    return 0


if __name__ == "__main__":
    main()
