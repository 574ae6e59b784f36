"""The paper's experiments as cells (``eval.sweep.Cell``), for a budget.

Experiments (names for ``--experiments``):

* ``synthetic`` (Table 2): the baseline and DQN, PPO, SAC on CRW/EE/POI/LPOI, several training seeds, paired
  evaluation episodes;
* ``sensing`` (Table 5, and one drone of each type): three drones on one animal in every team composition of
  D1/D2/D3 (mixed teams dealt at random each episode), MAPPO and the fleet baseline;
* ``fleets`` (Tables 3 and 4): 1, 2 and 3 D2 drones on one animal; 1:1, 2:2 and 3:3 drones to animals;
* ``pareto`` (the Pareto figure): PPO trained and evaluated over a sweep of ``reward.alpha``, and the baseline;
  beyond the paper, one PPO policy conditioned on alpha (trained with ``reward.alpha`` drawn per episode over the
  sweep's range) evaluated over a fine grid of alphas on the same episodes (``conditioned``);
* ``maps`` (the resource-map and disturbance-field figures);
* ``transfer`` (Tables 6-8, the SAC-vs-GPS figure): the synthetic experiment's policies (planned with it) on the
  replayed test-split tracks of every processed dataset (``datasets``), the baseline on the same episodes, a fit of
  the four models to each dataset's train split, SAC trained on the fitted prior and on the train-split tracks;
* ``landscapes`` (beyond the paper, ``docs/terrain.md``): the baseline, PPO trained on the paper's flat ground (the
  synthetic experiment's CRW runs) and PPO trained in the ``forest`` landscape, each on flat ground, savanna and
  forest, with where they fly (altitude above the ground, horizontal stand-off) as position densities.

Fleet cells use ``world.drone_spawn=spread`` throughout (three drones sharing an animal cannot be spawned the
authors' way, ``docs/paper-differences.md``), and the one-drone ``paper-multi`` reward (the authors' switch), so the
one-drone row is the same cell in Tables 3, 4 and 5's single rows.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

from wildsim import config as wcfg
from wildsim.eval.sweep import Cell
from wildsim.policies import baselines

EXPERIMENTS = ("synthetic", "sensing", "fleets", "pareto", "maps", "transfer", "landscapes")
BEHAVIOURS = ("crw", "ee", "poi", "lpoi")
LEARNERS = ("ppo", "sac", "dqn")
TEAMS = tuple(",".join(t) for t in itertools.combinations_with_replacement(("D1", "D2", "D3"), 3))
PAPER_ALPHA = 0.55
PAPER_SEED = 42


@dataclass(frozen=True)
class Budget:
    """How big every cell of a budget is."""

    name: str
    seeds: tuple[int, ...]  # training seeds of the synthetic experiment
    fleet_seeds: tuple[int, ...]  # training seeds of the fleet experiments
    steps: dict  # env steps per learner
    episodes: int  # paired evaluation episodes
    behaviours: tuple[str, ...] = BEHAVIOURS
    teams: tuple[str, ...] = TEAMS
    single_target: tuple[int, ...] = (1, 2, 3)  # D2 drones on one animal
    joint: tuple[int, ...] = (1, 2, 3)  # N D2 drones on N animals
    alphas: tuple[float, ...] = (0.25, 0.4, 0.55, 0.7, 0.85)
    pareto_steps: int = 2_000_000  # PPO per alpha
    pareto_seeds: tuple[int, ...] = (1,)  # PPO's training seeds per alpha
    args: dict = field(default_factory=dict)  # extra learner arguments per learner
    overrides: tuple[str, ...] = ()  # env overrides of every cell (smoke: short episodes)
    fit: dict = field(default_factory=dict)  # wildsim.data.fit.FitConfig fields of the transfer fits (default: its)
    transfer_seeds: tuple[int, ...] | None = None  # seeds of SAC on the fitted prior and on GPS (default: seeds)


BUDGETS = {
    "smoke": Budget(
        "smoke", seeds=(1, 2), fleet_seeds=(1,), episodes=4, behaviours=("crw", "ee"),
        steps={"ppo": 2048, "sac": 512, "dqn": 512, "mappo": 1024}, teams=("D1,D1,D1", "D1,D2,D3"),
        single_target=(1, 2, 3), joint=(1, 2), alphas=(0.3, 0.55, 0.8), pareto_steps=2048,
        args={"ppo": ["--num-envs", "16", "--steps-per-env", "32", "--minibatch", "128", "--eval-every", "1024",
                      "--eval-episodes", "2"],
              "sac": ["--num-envs", "8", "--learning-starts", "256", "--eval-every", "256", "--eval-episodes", "2"],
              "dqn": ["--num-envs", "8", "--learning-starts", "256", "--eval-every", "256", "--eval-episodes", "2"],
              "mappo": ["--num-envs", "16", "--steps-per-env", "32", "--epochs", "1", "--minibatch", "128",
                        "--eval-every", "512", "--eval-episodes", "2"]},
        overrides=("world.max_steps=64",), transfer_seeds=(1,),
        fit={"sim_steps": 500, "sim_paths": 2, "search_paths": 50, "motion_rounds": 2, "speed_rounds": 1}),
    "small": Budget(
        "small", seeds=(1, 2), fleet_seeds=(1,), episodes=100,
        steps={"ppo": 500_000, "sac": 40_000, "dqn": 200_000, "mappo": 200_000},
        pareto_steps=300_000, args={k: ["--eval-episodes", "16"] for k in ("ppo", "sac", "dqn", "mappo")}),
    "paper": Budget(
        "paper", seeds=(1, 2, 3), fleet_seeds=(1, 2, 3), episodes=100, pareto_seeds=(1, 2, 3),
        steps={"ppo": 2_000_000, "sac": 800_000, "dqn": 2_000_000, "mappo": 3_000_000}),
}


def _sets(budget: Budget, extra: list[str]) -> list[str]:
    items = list(budget.overrides) + extra
    return ["--set", *items] if items else []


def _overrides(items: list[str]) -> dict:
    return wcfg.parse_overrides(items)


def train_cell(name: str, budget: Budget, algo: str, preset: str, behaviour: str, seed: int, sets: list[str],
               steps: int | None = None) -> Cell:
    args = ["--preset", preset, "--behaviour", behaviour, "--total-steps", str(steps or budget.steps[algo]),
            "--seed", str(seed), *budget.args.get(algo, []), *_sets(budget, sets)]
    return Cell(name, "wildsim.eval.paper.cells:train", {"algo": algo, "args": args})


def eval_cell(name: str, budget: Budget, policy: str, label: str, preset: str, behaviour: str, sets: list[str]
              ) -> Cell:
    params = {"policy": policy, "label": label, "preset": preset, "behaviour": behaviour,
              "overrides": _overrides(list(budget.overrides) + sets), "episodes": budget.episodes,
              "first_seed": PAPER_SEED}
    return Cell(name, "wildsim.eval.paper.cells:evaluate", params, () if policy == "baseline" else (policy,))


def synthetic(budget: Budget) -> list[Cell]:
    cells, runs = [], []
    for b in budget.behaviours:
        cells.append(eval_cell(f"synthetic/eval/baseline/{b}", budget, "baseline", "baseline", "paper-single", b, []))
        for algo in LEARNERS:
            for s in budget.seeds:
                t = f"synthetic/train/{algo}/{b}/s{s}"
                cells.append(train_cell(t, budget, algo, "paper-single", b, s, []))
                cells.append(eval_cell(f"synthetic/eval/{algo}/{b}/s{s}", budget, t, algo, "paper-single", b, []))
                runs.append([t, algo, b, s])
    cells.append(Cell("figures/training_curves", "wildsim.eval.paper.cells:figure",
                      {"kind": "training_curves", "runs": runs}, tuple(r[0] for r in runs)))
    evals = [c for c in cells if c.fn.endswith(":evaluate")]
    setting = (f"{budget.name} budget, synthetic episodes ({budget.episodes} per evaluation, seeds "
               f"{', '.join(map(str, budget.seeds))} pooled)")
    cells += position_figures([[c.name, c.params["label"].upper() if c.params["label"] != "baseline" else "baseline",
                                c.params["behaviour"].upper()] for c in evals], setting, "paper-single")
    ppo = [c for c in evals if c.params["label"] == "ppo"]
    cells.append(reward_stills(ppo, f"{budget.name} budget, PPO on every movement model and seed"))
    return cells


def position_figures(panels: list[list[str]], setting: str, preset: str, grid: str | None = None) -> list[Cell]:
    """``figures/positions_side`` and ``figures/positions_top`` over evaluation cells: ``panels`` is [evaluation
    cell, row label, column label] of each (cells with the same labels pool into one panel); ``setting`` names the
    budget and episodes in the titles; ``preset`` gives the drone whose disturbance contours are drawn (its first)
    and the baseline's stand-off ring (``ratio`` x the drone's view range). General over the grid: learner x prior
    on synthetic episodes, learner x species on recorded tracks (``grid="gps"``: cells ``figures/positions_side_gps``
    and ``figures/positions_top_gps``, files ``positions_side_gps.png`` ...)."""
    from wildsim.policies.baselines import BaselineParams
    from wildsim.sim.evaluation import POSITIONS_EVERY

    cfg = wcfg.resolve(preset)
    drone = cfg.drones[0]
    deps = tuple(dict.fromkeys(p[0] for p in panels))
    common = {"panels": panels, "setting": setting, "every": POSITIONS_EVERY} | ({"dataset": grid} if grid else {})
    at = f"_{grid}" if grid else ""
    return [Cell(f"figures/positions_side{at}", "wildsim.eval.paper.cells:figure",
                 common | {"kind": "positions_side", "disturbance": wcfg.to_dict(cfg)["disturbance"],
                           "drone": drone.name, "multiplier": drone.multiplier}, deps),
            Cell(f"figures/positions_top{at}", "wildsim.eval.paper.cells:figure",
                 common | {"kind": "positions_top", "standoff_m": BaselineParams().ratio * drone.view_range}, deps)]


STILL_TARGETS = (0.06, 0.50, 0.75)  # total rewards whose episodes the reward-interpretation stills show


def reward_stills(evals: list[Cell], setting: str) -> Cell:
    """``figures/reward_stills``: a chase-camera frame of the episode nearest each of ``STILL_TARGETS`` among the
    evaluation cells ``evals`` (each re-run from its policy: the baseline or its training cell, a dependency). The
    paper's figure shows PPO's episodes: the synthetic experiment passes every PPO evaluation (each movement model
    and seed), so that episodes far from the usual 0.9 can be found; the caption says when none is near a target."""
    candidates = [[c.name, c.params["policy"], c.params["preset"], c.params["behaviour"], c.params["overrides"]]
                  for c in evals]
    deps = tuple(dict.fromkeys([c.name for c in evals] + [c.params["policy"] for c in evals
                                                          if c.params["policy"] != "baseline"]))
    return Cell("figures/reward_stills", "wildsim.eval.paper.cells:figure",
                {"kind": "reward_stills", "targets": list(STILL_TARGETS), "candidates": candidates,
                 "width": 800, "height": 450, "close": 0.05, "setting": setting}, deps)


def team_key(drones: str, n_animals: int) -> str:
    """A fleet's cell-name part: ``D1.D2.D3-a1``, ``random.D1.D2.D3-a1`` for a dealt team."""
    return drones.replace(":", ".").replace(",", ".") + f"-a{n_animals}"


def fleet(budget: Budget, drones: str, n_animals: int) -> list[Cell]:
    """MAPPO (trained per seed) and the fleet baseline on one fleet, spawned spread."""
    sets = [f"drones={drones}", f"n_animals={n_animals}", "world.drone_spawn=spread"]
    key = team_key(drones, n_animals)
    base = eval_cell(f"fleet/eval/baseline/{key}", budget, "baseline", "baseline", "paper-multi", "crw", sets)
    cells = [dataclasses.replace(base, params=base.params | {"fleet": dataclasses.asdict(baselines.FleetParams())})]
    for s in budget.fleet_seeds:
        t = f"fleet/train/mappo/{key}/s{s}"
        cells.append(train_cell(t, budget, "mappo", "paper-multi", "crw", s, sets))
        cells.append(eval_cell(f"fleet/eval/mappo/{key}/s{s}", budget, t, "mappo", "paper-multi", "crw", sets))
    return cells


def fleet_configs(budget: Budget, experiments: tuple[str, ...]) -> list[tuple[str, int]]:
    """The (drones, n_animals) fleets the chosen experiments need, each once."""
    out = []
    if "fleets" in experiments:
        out += [(",".join(["D2"] * n), 1) for n in budget.single_target]
        out += [(",".join(["D2"] * n), n) for n in budget.joint]
    if "sensing" in experiments:
        out += [(t if len(set(t.split(","))) == 1 else f"random:{t}", 1) for t in budget.teams]
        out += [(d, 1) for d in ("D1", "D2", "D3")]
    return list(dict.fromkeys(out))


def pareto(budget: Budget) -> list[Cell]:
    """PPO trained and evaluated at every alpha with every seed of ``budget.pareto_seeds`` (the paper's alpha too:
    the experiment's runs are its own, whatever else is planned, so its cells and weights stand alone), the baseline
    as a reference point, and the figure with the frontier's shape bootstrapped over seeds, then episodes."""
    cells, points = [], []
    for a in budget.alphas:
        for s in budget.pareto_seeds:
            sets = [f"reward.alpha={a}"]
            t, e = f"pareto/train/ppo/alpha{a}/s{s}", f"pareto/eval/ppo/alpha{a}/s{s}"
            cells.append(train_cell(t, budget, "ppo", "paper-single", "crw", s, sets, budget.pareto_steps))
            cells.append(eval_cell(e, budget, t, "ppo", "paper-single", "crw", sets))
            points.append([e, "ppo", a, s])
    cells.append(eval_cell("pareto/eval/baseline", budget, "baseline", "baseline", "paper-single", "crw", []))
    points.append(["pareto/eval/baseline", "baseline", PAPER_ALPHA, 0])
    cells.append(Cell("figures/pareto", "wildsim.eval.paper.cells:figure", {"kind": "pareto", "points": points},
                      tuple(p[0] for p in points)))
    return cells + conditioned(budget, points)


CONDITIONED_STEPS = 1  # the conditioned policy's training steps, in per-alpha policies' (``Budget.pareto_steps``)
GRID_STEP = 0.05  # the conditioned policy's evaluation grid: every GRID_STEP over the sweep's range
MIN_GRID = 9  # alphas of that grid, at least


def alpha_range(budget: Budget) -> tuple[float, float]:
    """The range of ``reward.alpha`` the conditioned policy trains over: the sweep's, lowest to highest."""
    return min(budget.alphas), max(budget.alphas)


def alpha_grid(budget: Budget) -> list[float]:
    """The alphas the conditioned policy is evaluated at: every ``GRID_STEP`` over ``alpha_range`` (both ends and
    every alpha of the sweep among them), at least ``MIN_GRID`` of them; a ``ValueError`` for a budget whose range
    is too narrow for that."""
    lo, hi = alpha_range(budget)
    grid = [round(lo + k * GRID_STEP, 4) for k in range(round((hi - lo) / GRID_STEP) + 1)]
    grid = sorted(set(grid) | set(budget.alphas))
    if len(grid) < MIN_GRID:
        raise ValueError(f"budget {budget.name}: alphas {budget.alphas} span {lo}..{hi}, {len(grid)} grid values at "
                         f"{GRID_STEP} apart; the conditioned policy's frontier needs at least {MIN_GRID}")
    return grid


def conditioned(budget: Budget, points: list[list]) -> list[Cell]:
    """The conditioned policy (ours, beyond the paper): PPO trained once per seed of ``budget.pareto_seeds`` with
    ``reward.alpha`` drawn per episode, uniform over the sweep's range, for ``CONDITIONED_STEPS`` times one per-alpha
    policy's steps; each run evaluated at every alpha of ``alpha_grid`` on the per-alpha evaluations' episode seeds
    (``cells.evaluate_grid``); and the figure of both frontiers, with the per-alpha ``points`` of ``pareto``."""
    lo, hi = alpha_range(budget)
    grid = alpha_grid(budget)
    cells, runs = [], []
    for s in budget.pareto_seeds:
        t, e = f"pareto/train/ppo-conditioned/s{s}", f"pareto/eval/ppo-conditioned/s{s}"
        cells.append(train_cell(t, budget, "ppo", "paper-single", "crw", s, [f"reward.alpha=uniform:{lo},{hi}"],
                                budget.pareto_steps * CONDITIONED_STEPS))
        base = eval_cell(e, budget, t, "ppo-conditioned", "paper-single", "crw", [])
        cells.append(Cell(e, "wildsim.eval.paper.cells:evaluate_grid", base.params | {"alphas": grid}, base.deps))
        runs.append([e, s])
    cells.append(Cell("figures/pareto_conditioned", "wildsim.eval.paper.cells:figure",
                      {"kind": "pareto_conditioned", "points": points, "conditioned": runs,
                       "steps": {"per_alpha": budget.pareto_steps,
                                 "conditioned": budget.pareto_steps * CONDITIONED_STEPS}},
                      tuple(dict.fromkeys([p[0] for p in points] + [r[0] for r in runs]))))
    return cells


def maps() -> list[Cell]:
    cfg = wcfg.resolve("paper-single")
    r = wcfg.to_dict(cfg)["resources"]
    return [Cell("figures/resource_map", "wildsim.eval.paper.cells:figure",
                 {"kind": "resource_map", "seed": 7, "half_width": cfg.world.animal_spawn_radius, "resources": r}),
            Cell("figures/disturbance_field", "wildsim.eval.paper.cells:figure",
                 {"kind": "disturbance_field", "disturbance": wcfg.to_dict(cfg)["disturbance"]})]


PROCESSED = Path("data/processed")  # where ``python -m wildsim.data.ingest`` writes by convention
GPS_LEARNER = "sac"  # trained on the fitted prior and on the GPS tracks (the paper's sac_vs_gps figure)


@dataclass(frozen=True)
class Dataset:
    """A processed track folder of the transfer experiment: its name (the folder's, in cell names), the folder as
    workers read it, the SHA-256 of the file it was ingested from (in the cells' params: new data, new ids), the
    fit overrides (``--fit-set``) and the number of its test-split episodes (from its ``ingest.json``)."""

    name: str
    folder: str
    source_sha256: str
    fit: dict = field(default_factory=dict)
    test_episodes: int | None = None


def datasets(folders: list[str] | None = None, fit_sets: list[str] = ()) -> list[Dataset]:
    """The datasets of ``folders`` (default: every ingested folder, one with ``ingest.json``, under
    ``data/processed/``), with ``fit_sets`` (``DATASET:KEY=VALUE``) as their fit overrides; ``ValueError`` naming
    the option for a folder that is not ingested, a duplicate name or a fit override of no dataset."""
    if folders is None:
        folders = [str(p.parent) for p in sorted(PROCESSED.glob("*/ingest.json"))]
    out = []
    for f in folders:
        record = Path(f) / "ingest.json"
        try:
            doc = json.loads(record.read_text())
            sha = doc["source_sha256"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ValueError(f"--data {f}: not an ingested track folder ({type(e).__name__} reading {record}); "
                             f"make one with python -m wildsim.data.ingest <csv> --out {f}") from None
        test = ((doc.get("summary") or {}).get("episodes") or {}).get("test")
        out.append(Dataset(Path(f).resolve().name, str(Path(f)), str(sha), test_episodes=test))
    names = [d.name for d in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"--data: two folders named {', '.join(dup)} (the folder's name names its cells)")
    fits: dict[str, list[str]] = {}
    for item in fit_sets:
        name, sep, kv = item.partition(":")
        if not sep or "=" not in kv:
            raise ValueError(f"--fit-set {item!r}: expected DATASET:KEY=VALUE, e.g. bats:poi_eps_m=100")
        from wildsim.data.fit import FitConfig

        if kv.split("=", 1)[0] not in FitConfig.__dataclass_fields__:
            raise ValueError(f"--fit-set {item!r}: no fit setting {kv.split('=', 1)[0]!r}; they are "
                             f"{', '.join(FitConfig.__dataclass_fields__)}")
        if name not in names:
            raise ValueError(f"--fit-set {item!r}: no dataset {name!r}; datasets are {', '.join(names) or 'none'}")
        fits.setdefault(name, []).append(kv)
    return [dataclasses.replace(d, fit=_overrides(fits.get(d.name, []))) for d in out]


def transfer_eval(name: str, budget: Budget, policy: str, label: str, ds: Dataset) -> Cell:
    """``policy`` on the dataset's replayed test-split tracks: the same episodes for all, each a distinct test
    episode (``replay.draw=by_seed``: drawn without replacement), as many as the budget's episodes or, when the split
    holds fewer, all of them once."""
    c = eval_cell(name, budget, policy, label, "paper-single", "replay", [])
    episodes = min(budget.episodes, ds.test_episodes) if ds.test_episodes else budget.episodes
    params = c.params | {"overrides": c.params["overrides"] | {"replay.data": ds.folder, "replay.split": "test",
                                                               "replay.draw": "by_seed"},
                         "source_sha256": ds.source_sha256, "episodes": episodes}
    return Cell(name, c.fn, params, c.deps)


def transfer(budget: Budget, sources: list[list], data: list[Dataset]) -> list[Cell]:
    """Per dataset: its fit, the baseline and every synthetic run (``sources``: [train cell, algo, prior, seed]) on
    its test tracks, SAC on its fitted prior and on its train-split tracks with their evaluations, and the
    SAC-vs-GPS figure; then the drone-position densities of all of them, learner x species."""
    cells = []
    algo = GPS_LEARNER
    for ds in data:
        fit = f"transfer/fit/{ds.name}"
        cells.append(Cell(fit, "wildsim.eval.paper.cells:fit", {"folder": ds.folder, "source_sha256": ds.source_sha256,
                                                                 "split": "train", "fit": budget.fit | ds.fit}))
        cells.append(transfer_eval(f"transfer/eval/baseline/{ds.name}", budget, "baseline", "baseline", ds))
        for t, a, prior, s in sources:
            cells.append(transfer_eval(f"transfer/eval/{a}/{prior}/s{s}/{ds.name}", budget, t, a, ds))
        evals = {"fitted": [], "gps": []}
        for s in budget.transfer_seeds or budget.seeds:
            common = ["--total-steps", str(budget.steps[algo]), "--seed", str(s), *budget.args.get(algo, [])]
            t = f"transfer/train/{algo}/fitted/{ds.name}/s{s}"
            cells.append(Cell(t, "wildsim.eval.paper.cells:train_fitted",
                              {"algo": algo, "args": ["--preset", "paper-single", *common, *_sets(budget, [])],
                               "fit": fit}, (fit,)))
            g = f"transfer/train/{algo}/gps/{ds.name}/s{s}"
            cells.append(Cell(g, "wildsim.eval.paper.cells:train",
                              {"algo": algo, "args": ["--preset", "paper-single", "--animals",
                                                      f"replay:{ds.folder}:train", *common, *_sets(budget, [])],
                               "source_sha256": ds.source_sha256}))
            for kind, run in (("fitted", t), ("gps", g)):
                e = f"transfer/eval/{algo}/{kind}/s{s}/{ds.name}"
                cells.append(transfer_eval(e, budget, run, f"{algo}-{kind}", ds))
                evals[kind].append(e)
        cells.append(Cell(f"figures/sac_vs_gps/{ds.name}", "wildsim.eval.paper.cells:figure",
                          {"kind": "sac_vs_gps", "dataset": ds.name, "budget": budget.name, **evals},
                          tuple(evals["fitted"] + evals["gps"])))
    if data:
        species = {c.name: c.name.rsplit("/", 1)[1] for c in cells if c.fn.endswith(":evaluate")}
        panels = [[c.name, c.params["label"].upper() if c.params["label"] != "baseline" else "baseline",
                   species[c.name]] for c in cells if c.name in species]
        setting = (f"{budget.name} budget, replayed test-split GPS tracks ({budget.episodes} episodes per "
                   "evaluation; a learner's priors and seeds pooled)")
        cells += position_figures(panels, setting, "paper-single", grid="gps")
    return cells


# The worlds of the landscapes experiment, as --set overrides of paper-single: the paper's bare plane measured with the
# same five visibility rays as the landscapes (its reward is the paper's: ``visibility.score`` stays ``visible``).
LANDSCAPE_SETS = {"flat": ["visibility.points=5"], "savanna": ["landscape=savanna"], "forest": ["landscape=forest"]}
TRAINED_IN = ("flat", "forest")  # where the landscapes experiment's PPO runs were trained


def landscapes(budget: Budget) -> list[Cell]:
    """PPO trained in the forest (every seed of the budget), and the baseline, PPO trained on flat ground (the
    synthetic experiment's ``synthetic/train/ppo/crw/s<seed>``, planned with it) and PPO trained in the forest
    evaluated in every world of ``LANDSCAPE_SETS`` on the same paired episode seeds; then the position figures,
    policy x world (``figures/positions_side_landscapes``, ``figures/positions_top_landscapes``)."""
    cells, panels = [], []
    runs = {"flat": {s: f"synthetic/train/ppo/crw/s{s}" for s in budget.seeds}, "forest": {}}
    for s in budget.seeds:
        t = f"landscapes/train/ppo/forest/s{s}"
        cells.append(train_cell(t, budget, "ppo", "paper-single", "crw", s, LANDSCAPE_SETS["forest"]))
        runs["forest"][s] = t
    for land, sets in LANDSCAPE_SETS.items():
        e = f"landscapes/eval/baseline/{land}"
        cells.append(eval_cell(e, budget, "baseline", "baseline", "paper-single", "crw", sets))
        panels.append([e, "baseline", land])
        for trained in TRAINED_IN:
            for s, t in runs[trained].items():
                e = f"landscapes/eval/ppo-{trained}/{land}/s{s}"
                cells.append(eval_cell(e, budget, t, "ppo", "paper-single", "crw", sets))
                panels.append([e, f"PPO trained {trained}", land])
    setting = (f"{budget.name} budget, CRW episodes ({budget.episodes} per evaluation, seeds "
               f"{', '.join(map(str, budget.seeds))} pooled); up: height above the animal")
    return cells + position_figures(panels, setting, "paper-single", grid="landscapes")


def plan(budget: str, experiments: tuple[str, ...] = EXPERIMENTS, data: list[Dataset] | None = None) -> list[Cell]:
    """Every cell of the chosen experiments at ``budget``; a clear error naming the valid budgets and
    experiments. ``transfer`` plans the synthetic experiment's training cells too, and runs on ``data`` (default:
    ``datasets()``; none: no cells at all)."""
    if budget not in BUDGETS:
        raise ValueError(f"--budget {budget!r}: unknown; budgets are {', '.join(BUDGETS)}")
    bad = [e for e in experiments if e not in EXPERIMENTS]
    if bad:
        raise ValueError(f"--experiments: unknown {', '.join(bad)}; experiments are {', '.join(EXPERIMENTS)}")
    b = BUDGETS[budget]
    cells: list[Cell] = []
    data = (datasets() if data is None else data) if "transfer" in experiments else []
    if "synthetic" in experiments or data or "landscapes" in experiments:
        syn = synthetic(b)  # transfer needs its training runs, landscapes its PPO runs on CRW
        if "synthetic" in experiments:
            cells += syn
        else:
            prefix = "synthetic/train/" if data else "synthetic/train/ppo/crw/"
            cells += [c for c in syn if c.name.startswith(prefix)]
    # The fleets seed by seed (every fleet's baseline, then every fleet's first seed, ...): the pool runs cells in
    # plan order, so a sweep cut short has covered every fleet once before it repeats any.
    fleets = [fleet(b, drones, n) for drones, n in fleet_configs(b, experiments)]
    cells += [c for group in fleets for c in group if c.params.get("policy") == "baseline"]
    for s in b.fleet_seeds:
        cells += [c for group in fleets for c in group if c.name.endswith(f"/s{s}")]
    if "pareto" in experiments:
        cells += pareto(b)
    if "maps" in experiments:
        cells += maps()
    if data:
        sources = next(c for c in syn if c.name == "figures/training_curves").params["runs"]
        cells += transfer(b, sources, data)
    if "landscapes" in experiments:
        cells += landscapes(b)
    return cells


TRAIN_FNS = (":train", ":train_fitted")


def estimate(cells: list[Cell], rates: dict[str, float]) -> dict:
    """Cell counts and the training CPU-hours of a plan: each training cell's steps over its learner's env-steps/s
    (``rates``, measured alone on one core). Evaluations are not counted: 100 episodes take well under a minute."""
    train_s = sum(int(c.params["args"][c.params["args"].index("--total-steps") + 1]) / rates[c.params["algo"]]
                  for c in cells if c.fn.endswith(TRAIN_FNS))
    return {"cells": len(cells), "train_cells": sum(c.fn.endswith(TRAIN_FNS) for c in cells),
            "eval_cells": sum(c.fn.endswith((":evaluate", ":evaluate_grid")) for c in cells),
            "train_cpu_hours": train_s / 3600.0}


def measured_rates(path: Path = Path("results/bench/learners.json")) -> dict[str, float]:
    """The learners' env-steps/s measured alone by ``python -m train.bench`` on this machine kind (committed)."""
    learners = json.loads(path.read_text())["learners"]
    return {k: float(v["env_steps_per_s"]) for k, v in learners.items()}
