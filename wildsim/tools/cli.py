"""What every command-line tool shares: one parser library, one vocabulary of flags, one-line errors.

    if __name__ == "__main__":
        cli.run(main)

Errors. A bad value, file or checkpoint (``ValueError`` and its kinds: ``ConfigError``, ``DataError``,
``CheckpointError``) or a failed read or write (``OSError``: a missing path, a full or read-only disk) prints
``error: <message>`` and exits with status 2; Ctrl-C exits with 130; anything else prints one line naming it as an
internal error and exits with status 1. ``WILDSIM_DEBUG=1`` in the environment shows the full traceback instead.
A bad flag is argparse's one-line ``error:`` and status 2, and so is a ``UserError`` (a bad value found after
parsing, e.g. ``config error: seed: must be >= 0``).

Parsers. Every tool parses with the standard library's ``argparse``, through ``parser`` (its help shows every
default) and the ``add_*`` functions below, each of which adds one shared flag with its one meaning (the
vocabulary, ``docs/cli.md``): ``--behaviour``, ``--animals``, ``--preset``, ``--set``, ``--seed``, ``--episodes``,
``--threads``, ``--out``. The learners' arguments are dataclasses (``train.common.CommonArgs``, cleanrl style):
``dataclass_parser`` turns one into flags (``--field-name``; help from the field's docstring; ``bool`` fields are
``--flag/--no-flag``), so every tool has one help layout, one error format (one line, status 2) and one way to add
a shared flag.

Records. ``command_line`` is the exact command a tool was run with (``python -m <tool> <argv>``, shell-quoted), and
``invocation`` what a tool records beside its results: that command, its ``--set`` overrides and the data folders
it read (``--animals``).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import os
import shlex
import sys
import textwrap
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path

DEBUG_VARIABLE = "WILDSIM_DEBUG"


class UserError(SystemExit):
    """A bad value the user gave, found after parsing (``raise UserError("config error: ...")``): through ``run``,
    the message on stderr and exit status 2, as for a bad flag. It is a ``SystemExit`` carrying the message, so a
    tool's ``main`` called from Python raises it with that text."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


def run(main: Callable[[list[str] | None], object], argv: list[str] | None = None) -> None:
    """Call ``main(argv)`` as a command-line entry point (see the module docstring); an ``int`` it returns is the
    exit status."""
    try:
        result = main(argv)
    except UserError as e:
        print(e.message, file=sys.stderr)
        raise SystemExit(2) from None
    except SystemExit:
        raise
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    except (ValueError, OSError) as e:
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    except Exception as e:
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(f"internal error: {type(e).__name__}: {e} (set {DEBUG_VARIABLE}=1 for the traceback, and please "
              f"report it)", file=sys.stderr)
        raise SystemExit(1) from None
    if isinstance(result, int) and not isinstance(result, bool):
        raise SystemExit(result)


# Parsers ------------------------------------------------------------------------------------------------------


def _shown(value) -> str:
    """A default as one would type it: lists and tuples space-separated."""
    if isinstance(value, list | tuple):
        return " ".join(str(v) for v in value)
    return str(value)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """The description and epilog as written; every flag's help ends with its default (unless the help already
    says it, or there is none to show: None, off, empty)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text.lower() or default is None or default is argparse.SUPPRESS or default is False
                or (isinstance(default, list | tuple) and not default) or not action.option_strings
                or isinstance(action, argparse._HelpAction | argparse._VersionAction)):
            return text
        return f"{text} (default: {_shown(default).replace('%', '%%')})"


def program(tool: str) -> str:
    """How the tool ``tool`` (its module: ``wildsim.train.ppo``, ``wildsim.eval.evaluate``, ...) was started:
    ``wildsim train ppo`` through the ``wildsim`` command (which names itself in ``sys.argv[0]``), ``python -m
    wildsim.train.ppo`` (or, from a checkout's root, the same without ``wildsim.``) as a module, else (called from
    Python) ``python -m <tool>``."""
    if sys.argv and sys.argv[0].startswith("wildsim "):
        return sys.argv[0]
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    name = (getattr(spec, "name", None) or "").removesuffix(".__main__")
    return f"python -m {name if name in (tool, tool.removeprefix('wildsim.')) else tool}"


def parser(prog: str, doc: str | None, epilog: bool = False) -> argparse.ArgumentParser:
    """An ``argparse`` parser for the tool ``prog`` (its module, named as it was started, ``program``) whose help
    shows every default: the description is the first paragraph of ``doc`` (a module docstring), and with
    ``epilog`` the rest of it follows the flags."""
    parts = (doc or "").strip().split("\n\n")
    return argparse.ArgumentParser(prog=program(prog), description=parts[0], formatter_class=HelpFormatter,
                                   epilog="\n\n".join(parts[1:]) if epilog and len(parts) > 1 else None)


def integer(lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``lo..hi`` (either may be None: unbounded), else the one-line error."""
    top = "2**63 - 1" if hi == 2**63 - 1 else hi
    want = (f"in {lo}..{top}" if lo is not None and hi is not None else f">= {lo}" if lo is not None
            else f"<= {hi}" if hi is not None else "an integer")

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: must be an integer") from None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{text}: must be {want}")
        return value

    parse.__name__ = "integer"
    return parse


def add_alias(p: argparse.ArgumentParser, old: str, new: str) -> None:
    """``old`` as a deprecated spelling of the flag ``new`` (already added): hidden from the help, it does what
    ``new`` does after a one-line warning on stderr."""
    target = next(a for a in p._actions if new in a.option_strings)

    class Alias(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            print(f"warning: {old} is deprecated; use {new}", file=sys.stderr)
            target(parser, namespace, values, new)

    p.add_argument(old, dest=target.dest, nargs=target.nargs, type=target.type, metavar=target.metavar,
                   default=argparse.SUPPRESS, help=argparse.SUPPRESS, action=Alias)


def behaviours(values: str | Sequence[str] | None, many: bool = True) -> list[str]:
    """The behaviours that ``--behaviour`` values name: each value one registered model (``wildsim.task.animals
    .names()``, a third party's too) or comma-separated ones, ``all`` every synthetic model (the paper's four,
    ``wildsim.task.animals.synthetic()``); ``ValueError`` for an unknown one."""
    from wildsim.task import animals

    if values is None:
        return []
    names = animals.names()
    out: list[str] = []
    for value in [values] if isinstance(values, str) else values:
        for name in filter(None, value.split(",")):
            if name == "all" and many:
                out += animals.synthetic()
            elif name in names:
                out.append(name)
            else:
                raise ValueError(f"unknown {name!r}; choose from {', '.join(names)}" + (" or all" if many else ""))
    return list(dict.fromkeys(out))


class _Behaviours(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        try:
            setattr(namespace, self.dest, behaviours(values))
        except ValueError as e:
            parser.error(f"argument {option_string}: {e}")


def add_behaviour(p: argparse.ArgumentParser, many: bool = False, default: str | None = "crw",
                  help: str | None = None) -> None:
    """``--behaviour``: the animal movement model (any registered one, ``wildsim.task.animals.names()``); with
    ``many``, one or more (space- or comma-separated, ``all``: the synthetic models), parsed into a list."""
    from wildsim.task import animals

    names = animals.names()
    if many:
        text = help or (f"animal movement models: one or more of {', '.join(names)}, or all "
                        f"({', '.join(animals.synthetic())})")
        p.add_argument("--behaviour", nargs="+", action=_Behaviours, metavar="MODEL",
                       default=None if default is None else behaviours(default),
                       help=text if default is None or "default" in text else f"{text} (default: {default})")
    else:
        p.add_argument("--behaviour", default=default, choices=names, help=help or "animal movement model")


def add_animals(p: argparse.ArgumentParser, help: str | None = None) -> None:
    """``--animals replay:FOLDER[:SPLIT]``: recorded tracks (a folder of ``python -m wildsim.data.ingest``) instead
    of a ``--behaviour``."""
    p.add_argument("--animals", default=None, metavar="replay:FOLDER[:SPLIT]",
                   help=help or "replay recorded tracks of a processed folder (python -m wildsim.data.ingest) "
                                "instead of --behaviour; SPLIT is train, test or all")


def add_preset(p: argparse.ArgumentParser, default: str | None = "paper-single", help: str | None = None) -> None:
    """``--preset``: the environment preset (``wildsim.config.PRESETS``)."""
    from wildsim.config import PRESETS

    p.add_argument("--preset", default=default, choices=sorted(PRESETS), help=help or "environment preset")


def add_set(p: argparse.ArgumentParser, help: str | None = None, metavar: str = "KEY=VALUE") -> None:
    """``--set KEY=VALUE ...``: overrides of the configuration the tool runs with, by dotted path (the env config,
    ``wildsim.config``, wherever the tool builds a simulator)."""
    p.add_argument("--set", nargs="*", default=[], metavar=metavar,
                   help=help or "env config overrides by dotted path, e.g. reward.alpha=0.5 drones=D1,D2")


def add_seed(p: argparse.ArgumentParser, default: int, help: str) -> None:
    """``--seed N``: the run's base seed (a learner's run seed; an evaluation's first episode seed)."""
    p.add_argument("--seed", type=integer(0, 2**63 - 1), default=default, metavar="N", help=help)


def add_episodes(p: argparse.ArgumentParser, default: int, help: str = "episodes (seeds --seed, --seed + 1, ...)"
                 ) -> None:
    """``--episodes N``: how many episodes are run (episode ``i`` has seed ``--seed`` + i)."""
    p.add_argument("--episodes", type=integer(1), default=default, metavar="N", help=help)


THREADS_HELP = "CPU threads this process may use: torch's and MuJoCo's batch threads (rays, dynamic physics); 0: all"


def add_threads(p: argparse.ArgumentParser, default: int, help: str = THREADS_HELP) -> None:
    """``--threads N``: CPU threads the process may use (``threads`` resolves 0 to every CPU)."""
    p.add_argument("--threads", type=integer(0, 1024), default=default, metavar="N", help=help)


def threads(n: int) -> int:
    """The thread count ``--threads n`` means: n up to the CPUs of this process (0: all of them; more threads than
    CPUs only wait on each other), applied to torch when it is loaded."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    count = min(n, cpus) if n else cpus
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(count)
    return count


def add_out(p: argparse.ArgumentParser, help: str, default: Path | str | None = None) -> None:
    """``--out PATH``: where the tool writes (a folder, or the file of a one-file tool)."""
    p.add_argument("--out", type=Path, default=None if default is None else Path(default), metavar="PATH",
                   help=help)


# Dataclass arguments ------------------------------------------------------------------------------------------


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass and its bases (``x: int = 1`` then ``\"\"\"help\"\"\"``)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body
        for stmt, nxt in zip(body, body[1:], strict=False):
            if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and isinstance(nxt, ast.Expr)
                    and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
                docs[stmt.target.id] = " ".join(nxt.value.value.split())
    return docs


def _field_kwargs(name: str, hint, default) -> dict:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):  # X | None
        rest = [a for a in args if a is not type(None)]
        return _field_kwargs(name, rest[0], default) if len(rest) == 1 else {}
    if hint is bool:
        return {"action": argparse.BooleanOptionalAction}
    if origin is typing.Literal:
        return {"choices": list(args)}
    if origin is tuple:
        return {"type": args[0], "nargs": "+" if default else "*"}
    if name == "behaviour":
        from wildsim.task import animals

        return {"type": hint, "choices": list(animals.synthetic())}
    if name == "preset":
        from wildsim.config import PRESETS

        return {"type": hint, "choices": sorted(PRESETS)}
    return {"type": hint}


METAVARS = {"set": "KEY=VALUE", "animals": "replay:FOLDER:SPLIT", "out": "PATH", "resume": "RUN", "seed": "N",
            "threads": "N", "hidden": "SIZE"}


def dataclass_parser(cls: type, prog: str, doc: str | None = None) -> argparse.ArgumentParser:
    """A parser with one flag per field of the dataclass ``cls``: ``--field-name VALUE`` (``bool``:
    ``--field-name/--no-field-name``; ``tuple[X, ...]``: several values; ``Literal``: its choices; ``behaviour``
    and ``preset``: the known models and presets), its help the field's docstring, its default the field's."""
    p = parser(prog, doc or cls.__doc__, epilog=True)
    hints, docs = typing.get_type_hints(cls), field_docs(cls)
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        kw = _field_kwargs(f.name, hints[f.name], default)
        flag = "--" + f.name.replace("_", "-")
        metavar = {} if "choices" in kw or "action" in kw else {"metavar": METAVARS.get(f.name, f.name.upper())}
        p.add_argument(flag, dest=f.name, default=default, help=docs.get(f.name, "").replace("%", "%%"),
                       **metavar, **kw)
    return p


def parse_dataclass(cls: type, argv: list[str] | None, prog: str, doc: str | None = None):
    """``cls`` from the command line ``argv`` (``dataclass_parser``)."""
    ns = dataclass_parser(cls, prog, doc).parse_args(argv)
    hints = typing.get_type_hints(cls)
    kw = {k: tuple(v) if typing.get_origin(hints[k]) is tuple else v for k, v in vars(ns).items()}
    return cls(**kw)


# Records ------------------------------------------------------------------------------------------------------


def command_line(prog: str, argv: Sequence[str] | None = None) -> str:
    """The exact command the tool ``prog`` ran as: how it was started (``program``: ``python -m <module>`` or
    ``wildsim <command>``) and ``argv`` (the process's own arguments when None), shell-quoted so that it can be
    pasted back."""
    return shlex.join([*shlex.split(program(prog)), *(sys.argv[1:] if argv is None else argv)])


def invocation(prog: str, argv: Sequence[str] | None = None, overrides: Sequence[str] = (),
               data: Sequence[str | None] = ()) -> dict:
    """What a tool records beside its results: ``command`` (``command_line``), ``set`` (its ``--set`` overrides)
    and ``data`` (the data folders it read, e.g. ``--animals replay:FOLDER:SPLIT``; None left out)."""
    return {"command": command_line(prog, argv), "set": list(overrides), "data": [d for d in data if d]}
