"""The ``wildsim`` command (also ``python -m wildsim``): every tool under one name.

    wildsim train ppo --preset paper-single --behaviour crw --total-steps 2000000 --seed 1
    wildsim eval --policy baseline --behaviour crw --episodes 100
    wildsim COMMAND --help

Each command passes the rest of its line to one tool's ``main(argv)`` through ``wildsim.tools.cli.run``: ``wildsim eval
ARGS`` is ``python -m wildsim.eval.evaluate ARGS`` (and, from a checkout's root, ``python -m eval.evaluate ARGS``).
The table below names the tools' modules; a tool is imported only when its command runs, so ``wildsim --help`` is
fast. This is the one module of ``wildsim`` itself that names the learners and tools (``wildsim.train``,
``wildsim.eval``); the library never imports them.
"""

from __future__ import annotations

import importlib
import sys

# command -> (module with main(argv), one line of help); "train" takes a learner: wildsim train ppo ...
TRAIN = {
    "ppo": ("wildsim.train.ppo", "train PPO (rsl-rl-lib) on the batched simulator"),
    "sac": ("wildsim.train.sac", "train soft actor-critic"),
    "dqn": ("wildsim.train.dqn", "train branching dueling DQN"),
    "mappo": ("wildsim.train.mappo", "train MAPPO for drone fleets"),
    "bench": ("wildsim.train.bench", "the learners' training benchmark"),
}
COMMANDS: dict[str, tuple[str, str] | dict[str, tuple[str, str]]] = {
    "train": TRAIN,
    "eval": ("wildsim.eval.evaluate", "evaluate policies with the paper's metrics on paired episode seeds"),
    "video": ("wildsim.eval.video", "render one episode to an .mp4"),
    "view": ("wildsim.eval.view", "fly a policy live in MuJoCo's viewer (needs a display)"),
    "main": ("wildsim.eval.main", "the main job: the baseline on four behaviours, PPO on CRW, videos"),
    "table2": ("wildsim.eval.table2", "the paper's Table 2 on this machine"),
    "fidelity": ("wildsim.eval.fidelity", "compare the kinematic and dynamic fidelities"),
    "paper": ("wildsim.eval.paper.__main__", "plan, run and report the paper's experiments"),
    "transfer": ("wildsim.eval.transfer", "transfer to recorded tracks (the paper's Tables 6-8)"),
    "choose-alpha": ("wildsim.eval.choose_alpha", "pick reward.alpha from a conditioned policy's measured frontier"),
    "ingest": ("wildsim.data.ingest", "ingest a Movebank CSV into a folder of replay episodes"),
    "fit": ("wildsim.data.fit", "fit the animal models to a processed track folder and score them"),
    "bench": ("wildsim.tools.bench", "the simulator's throughput benchmark"),
    "data-bench": ("wildsim.data.bench", "timings of the track pipeline (ingest, fit)"),
    "baselines": ("wildsim.tools.baseline_grid", "grid search of the rule-based baseline"),
    "docs": ("wildsim.eval.docs", "rewrite (or --check) the docs' blocks generated from committed results"),
    "agree": ("wildsim.eval.agree", "does a regenerated result agree with the committed one, within a tolerance"),
}


def usage() -> str:
    """``wildsim --help``: one line per command."""
    rows = []
    for name, entry in COMMANDS.items():
        subs = entry.items() if isinstance(entry, dict) else [("", entry)]
        rows += [(f"{name} {sub}".strip(), text) for sub, (_, text) in subs]
    width = max(len(r[0]) for r in rows)
    lines = [f"  {name:<{width}}  {text}" for name, text in rows]
    head = "usage: wildsim COMMAND [ARGS ...]   (or: python -m wildsim COMMAND [ARGS ...])\n\n"
    head += "Each command runs one tool with the rest of the line; wildsim COMMAND --help lists its options.\n\n"
    return head + "commands:\n" + "\n".join(lines)


def fail(message: str) -> None:
    print(f"error: {message} (see wildsim --help)", file=sys.stderr)
    raise SystemExit(2)


def main(argv: list[str] | None = None) -> None:
    """Run ``wildsim COMMAND [ARGS ...]`` (the console script)."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage(), file=sys.stdout if args else sys.stderr)
        raise SystemExit(0 if args else 2)
    if args[0] == "--version":
        from wildsim import __version__

        print(f"wildsim {__version__}")
        return
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        fail(f"unknown command {name!r}; the commands are {', '.join(COMMANDS)}")
    entry, prog = COMMANDS[name], f"wildsim {name}"
    if isinstance(entry, dict):
        if rest and rest[0] in ("-h", "--help"):
            print(f"usage: {prog} {'|'.join(entry)} [ARGS ...]\n")
            print("\n".join(f"  {sub:<{max(map(len, entry))}}  {text}" for sub, (_, text) in entry.items()))
            return
        if not rest:
            fail(f"{prog} needs one of {', '.join(entry)}")
        if rest[0] not in entry:
            fail(f"unknown {name} command {rest[0]!r}; the {name} commands are {', '.join(entry)}")
        entry, prog, rest = entry[rest[0]], f"{prog} {rest[0]}", rest[1:]
    from wildsim.tools import cli

    tool = importlib.import_module(entry[0])
    sys.argv = [prog, *rest]  # usage lines of the tools that take their name from argv[0] say "wildsim ..."
    cli.run(tool.main, rest)


if __name__ == "__main__":
    main()
