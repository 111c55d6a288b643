"""The project's house plan: every artifact path of the pipeline, and the names of its pairs
(read from ``pairs.yaml``), reward models and baselines, in one place.

A :class:`Layout` is rooted at a project directory, so library code never resolves a path
against the working directory; ``dvc.yaml`` names the same paths (``tests/test_layout.py``
checks that the two agree).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from dpwa_cli.errors import DpwaError

#: the splits every table stage writes
SPLITS = ("train", "val", "test")

#: state encoders of the reward GAN, and its training variants: ``full`` (all domains, one-hot
#: actions), ``fullfactored`` (all domains, factored actions), ``nohotel`` (no Hotel dialogues,
#: factored actions; the transfer study, paper §5.3), ``nohotel-nodomain`` (no Hotel dialogues,
#: factored actions without their domain columns: the intervention on the no-Hotel reward)
ENCODERS = ("vae", "ae")
REWARD_VARIANTS = ("full", "fullfactored", "nohotel", "nohotel-nodomain")
#: the reward models the pipeline builds (its reward@ stages), each gan-<encoder>-<variant>
REWARD_MODEL_NAMES = ("gan-vae-full", "gan-vae-nohotel", "gan-ae-full", "gan-ae-nohotel",
                      "gan-vae-fullfactored", "gan-vae-nohotel-nodomain")

#: the reward models the transfer stage compares on the held-out domain (paper §5.3): one-hot
#: and factored actions with every domain seen, factored actions without the held-out one, and
#: the same without the actions' domain columns
TRANSFER_REWARD_MODELS = ("gan-vae-full", "gan-vae-fullfactored", "gan-vae-nohotel",
                          "gan-vae-nohotel-nodomain")

#: a pair's learned reward name -> the reward model (reward@ stage) it reads
REWARD_MODELS = {
    "gan-vae": "gan-vae-full",
    "gan-ae": "gan-ae-full",
    "gan-vae-nohotel": "gan-vae-nohotel",
    "gan-vae-full-factored": "gan-vae-fullfactored",
    "gan-vae-nohotel-nodomain": "gan-vae-nohotel-nodomain",
}

#: the stage that checks params.yaml whole before any other stage runs (each depends on it)
PARAMS_STAGE = "params"

#: prefix of the transfer study's pairs (paper §5.3): trained and evaluated on a few domains' goals
TRANSFER_PREFIX = "transfer-"

#: the params group of the transfer study (its goal domains and frame budget): a pair whose
#: variant it is trains and is evaluated on those domains' goals only
TRANSFER_GROUP = "transfer"

#: the pairs table, the one place a pair is named (dvc.yaml imports it through ``vars``)
PAIRS_FILE = Path(__file__).resolve().parents[1] / "pairs.yaml"


@dataclass(frozen=True)
class PairRow:
    """One row of ``pairs.yaml`` (the file says what each field means)."""

    name: str
    agent: str
    reward: str
    algorithm: str
    variant: str
    title: str
    inputs: tuple[tuple[str, str], ...]  # (reward, path), (start, path): dvc.yaml's deps
    settings: tuple[tuple[str, Any], ...] = ()  # config fields the pair fixes

    @property
    def transfer(self) -> bool:
        return self.variant == TRANSFER_GROUP


#: a row's fields: the required ones (each a non-empty string, but inputs), and settings (optional)
_ROW_FIELDS = ("agent", "reward", "algorithm", "variant", "title", "inputs")
_OPTIONAL_FIELDS = ("settings",)
#: the two inputs every row names (dvc.yaml's two deps of its train@ stage)
_INPUTS = ("reward", "start")
#: the trainers a row's ``algorithm`` may name: the keys of ``agents.registry.ALGORITHMS``, which
#: checks at import that the two agree (kept here so pairs.yaml is checked without torch)
ALGORITHM_NAMES = ("dqn", "ppo")
#: the params groups a row's ``variant`` may name: its algorithm's own, a group overlaying the
#: ppo group (gail, airl, supervised), the dqn group (paper_code: the rule-expert pairs), or the
#: transfer study's (tests/test_params.py checks that each is a group of params_schema.SCHEMA)
VARIANT_GROUPS = (*ALGORITHM_NAMES, "gail", "airl", "supervised", "paper_code", TRANSFER_GROUP)
#: an agent's or reward's name: lower-case words joined by "-" (the CLI's choices, a stage name)
_NAME = re.compile(r"[a-z0-9]+(-[a-z0-9]+)*")


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a mapping that gives one key twice (PyYAML keeps the last
    silently, so a duplicate row would replace the first without a word)."""


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False):
    first: dict[Any, int] = {}
    for key_node, _ in node.value:
        key, line = loader.construct_object(key_node, deep=True), key_node.start_mark.line + 1
        try:
            if key in first:
                raise yaml.constructor.ConstructorError(
                    None, None, f"{key!r} given twice (first on line {first[key]})",
                    key_node.start_mark)
        except TypeError:  # an unhashable key: the base constructor says so
            break
        first[key] = line
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def _shown_path(path: Path) -> str:
    """``path`` as errors name it: relative to the working directory when inside it."""
    try:
        return Path(path).resolve().relative_to(Path.cwd().resolve()).as_posix()
    except (ValueError, OSError):
        return str(path)


def _row_problem(name: Any, row: Any) -> str | None:
    """What is wrong with one row of the table (a field and what it expects), or None."""
    if not isinstance(name, str) or not name:
        return f"pair {name!r}: a pair's name must be a non-empty string"
    if not isinstance(row, dict):
        return f"pair {name}: expected a mapping of the fields {', '.join(_ROW_FIELDS)}"
    for field in row:
        if field not in _ROW_FIELDS + _OPTIONAL_FIELDS:
            return (f"pair {name}: unknown field {field!r} (expected "
                    f"{', '.join(_ROW_FIELDS + _OPTIONAL_FIELDS)})")
    for field in _ROW_FIELDS:
        if field not in row:
            return f"pair {name}: field {field}: missing"
    for field in ("agent", "reward", "algorithm", "variant", "title"):
        value = row[field]
        if not isinstance(value, str) or not value.strip():
            return f"pair {name}: field {field}: expected a non-empty string, got {value!r}"
    for field in ("agent", "reward"):
        if not _NAME.fullmatch(row[field]):
            return (f"pair {name}: field {field}: expected lower-case words joined by '-', got "
                    f"{row[field]!r}")
    if row["algorithm"] not in ALGORITHM_NAMES:
        return (f"pair {name}: field algorithm: unknown algorithm {row['algorithm']!r} "
                f"(expected one of {', '.join(ALGORITHM_NAMES)})")
    if row["variant"] not in VARIANT_GROUPS:
        return (f"pair {name}: field variant: unknown params group {row['variant']!r} "
                f"(expected one of {', '.join(VARIANT_GROUPS)})")
    inputs = row["inputs"]
    if not isinstance(inputs, dict) or set(inputs) != set(_INPUTS) or not all(
            isinstance(v, str) and v.strip() for v in inputs.values()):
        return (f"pair {name}: field inputs: expected {{reward: <path>, start: <path>}}, got "
                f"{inputs!r}")
    settings = row.get("settings")
    if settings is not None and (not isinstance(settings, dict) or not all(
            isinstance(k, str) and isinstance(v, bool | int | float | str)
            for k, v in settings.items())):
        return (f"pair {name}: field settings: expected a mapping of config field -> number, "
                f"string or true/false, got {settings!r}")
    transfer = TRANSFER_PREFIX if row["variant"] == TRANSFER_GROUP else ""
    if name != f"{transfer}{row['agent']}-{row['reward']}":
        return (f"pair {name}: its name must be agent-reward ({row['agent']}-{row['reward']}, "
                f"{TRANSFER_PREFIX}... in the transfer study)")
    return None


def read_pairs(path: Path = PAIRS_FILE) -> dict[str, PairRow]:
    """``pairs.yaml``'s rows by pair name, in file order, the whole table checked first: a
    duplicate key, a missing or unknown field, a wrong type or an unknown algorithm is one
    DpwaError naming the file, the row and the field."""
    where = _shown_path(path)
    try:
        data = yaml.load(Path(path).read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except OSError as exc:
        raise DpwaError(f"{where}: cannot read the pairs table ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise DpwaError(f"{where}: not UTF-8 text (expected the pairs table)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise DpwaError(f"{where}: {at}{problem}") from None
    table = data.get("pairs") if isinstance(data, dict) else None
    if not isinstance(table, dict) or not table:
        raise DpwaError(f"{where}: expected a top-level 'pairs' mapping of pair name -> row")
    rows = {}
    for name, row in table.items():
        problem = _row_problem(name, row)
        if problem is not None:
            raise DpwaError(f"{where}: {problem}")
        rows[name] = PairRow(name, row["agent"], row["reward"], row["algorithm"], row["variant"],
                             row["title"], tuple((k, row["inputs"][k]) for k in _INPUTS),
                             tuple((row.get("settings") or {}).items()))
    return rows


#: the agent x reward pairs of the pipeline by name (one train@ and one evaluate@ stage each)
PAIR_ROWS: dict[str, PairRow] = read_pairs()
PAIRS = tuple(PAIR_ROWS)

#: the baseline@ stages: evaluated like a pair, never trained
BASELINES = ("rule", "random", "supervised-warmup")

#: the warm start's name where an agent is named (``dpwa_cli.agents.load``, the judges)
WARM_START = "warm-start"
#: the rule policy's name there: code, so no model file to hash
RULE_AGENT = "rule"


# ----------------------------------------------------------- file names inside the outputs
# Every module names a file inside an output directory through these (a stage writes into a
# scratch directory first, so it needs the names, not only the Layout's paths).

#: one training run's directory (models/policy/<pair>/seed<k>; also a reward@ stage's curve):
#: its learning curve, its best and last policies, the state an interrupted run resumes from
CURVE_FILE = "curve.tsv"
BEST_FILE = "best.pt"
LAST_FILE = "last.pt"
RESUME_FILE = "resume.pt"
#: the checkpoints a trained run's policy is loaded from, by the name agents are asked for
RUN_CHECKPOINTS = {"best": BEST_FILE, "last": LAST_FILE}
#: a reward@ stage's directory: the frozen reward model, and its trainer's resume state
REWARD_MODEL_FILE = "model.pt"
REWARD_CHECKPOINT_FILE = "checkpoint.pt"
#: the pretrain stage's directory: the supervised warm start (and a discriminator per kind)
WARM_START_FILE = "policy.pt"
#: the vocab stage's directory: the action vocabulary (and a table per split)
VOCAB_FILE = "actions.json"
#: the metrics directory's stage summaries
PARAMS_CHECK_FILE = "params.json"
PREPROCESS_METRICS_FILE = "preprocess.json"
DATA_METRICS_FILE = "data.json"
PRETRAIN_METRICS_FILE = "pretrain.json"
TRANSFER_METRICS_FILE = "transfer.json"
EVAL_DIR = "eval"  # an evaluate@/baseline@ result per pair or baseline
DIALOGUES_DIR = "dialogues"  # an evaluate@/baseline@ per-dialogue table per pair or baseline
REWARD_METRICS_DIR = "reward"  # a reward@ stage's summary per reward model
#: the report's directory (reports/): the document, every summary number, the judges' results
#: (an input), the mean curves, the figures and the headline metrics
RESULTS_FILE = "results.md"
REPORT_METRICS_FILE = "metrics.json"
JUDGES_FILE = "judges.json"
REPORT_CURVES_DIR = "curves"
FIGURES_DIR = "figures"
HEADLINE_DIR = "metrics"
HEADLINE_FILE = "headline.json"  # the one file DVC shows as metrics: success by world and pair
SEEDS_DIR = "seeds"  # every per-seed value the report's Claims test, a file per pair
RUN_DIR = "run"  # the run the report was made from: its params, dvc.lock, provenance
RUN_PARAMS_FILE = "params.yaml"
RUN_LOCK_FILE = "dvc.lock"
PROVENANCE_FILE = "provenance.json"
#: the report's figures (reports/figures/), by the paper's figure they redo
FIGURE_FILES = {"fig1": "dqn_family.png", "fig2": "reward_during_training.png",
                "fig3": "ppo_family.png", "fig4": "transfer.png", "q": "dqn_q_values.png"}


def seed_dir_name(seed: int | str) -> str:
    """A training run's directory inside its pair's: ``seed<k>``."""
    return f"seed{seed}"


def model_file(name: str) -> str:
    """A model named ``name`` (an autoencoder, a discriminator): ``<name>.pt``."""
    return f"{name}.pt"


def json_file(name: str) -> str:
    """A JSON file named for its pair, reward model, goal model or headline: ``<name>.json``."""
    return f"{name}.json"


def table_file(split: str) -> str:
    """A split's table: ``<split>.parquet``."""
    return f"{split}.parquet"


def tsv_file(name: str) -> str:
    """A pair's mean curve or a reward model's training curve: ``<name>.tsv``."""
    return f"{name}.tsv"


@dataclass(frozen=True)
class Layout:
    """Where each artifact of the project rooted at ``root`` lives."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    # data ---------------------------------------------------------------------------------
    @property
    def raw_dir(self) -> Path:
        """The fetched MultiWOZ files (split archives, DB, goal models, da_slot_cnt.json)."""
        return self.root / "data" / "raw" / "multiwoz"

    @property
    def db_dir(self) -> Path:
        return self.raw_dir / "db"

    @property
    def processed_dir(self) -> Path:
        """The preprocess stage's state tables."""
        return self.root / "data" / "processed"

    def processed_table(self, split: str) -> Path:
        return self.processed_dir / table_file(split)

    @property
    def vocab_dir(self) -> Path:
        """The vocab stage's outputs: the action vocabulary and the action-labelled tables."""
        return self.root / "data" / "vocab"

    @property
    def vocab(self) -> Path:
        return self.vocab_dir / VOCAB_FILE

    def vocab_table(self, split: str) -> Path:
        return self.vocab_dir / table_file(split)

    @property
    def goals_dir(self) -> Path:
        return self.root / "data" / "goals"

    def goal_model(self, name: str) -> Path:
        """A goal model the goals stage writes (convlab1, convlab2, corpus)."""
        return self.goals_dir / json_file(name)

    # models -------------------------------------------------------------------------------
    @property
    def models_dir(self) -> Path:
        return self.root / "models"

    def autoencoder(self, kind: str) -> Path:
        return self.models_dir / "autoencoder" / model_file(kind)

    @property
    def reward_root(self) -> Path:
        return self.models_dir / "reward"

    def reward_dir(self, name: str) -> Path:
        """One reward@ stage's directory (its model, and its checkpoint while it trains)."""
        return self.reward_root / name

    def reward_model(self, name: str) -> Path:
        return self.reward_dir(name) / REWARD_MODEL_FILE

    @property
    def pretrain_dir(self) -> Path:
        """The pretrain stage's warm-start policy and GAIL/AIRL discriminators."""
        return self.models_dir / "pretrain"

    @property
    def warm_start(self) -> Path:
        return self.pretrain_dir / WARM_START_FILE

    def discriminator(self, kind: str) -> Path:
        return self.pretrain_dir / model_file(kind)

    @property
    def policy_dir(self) -> Path:
        """Every train@ stage's runs, one directory per pair."""
        return self.models_dir / "policy"

    def pair_dir(self, pair: str) -> Path:
        return self.policy_dir / pair

    def seed_dir(self, pair: str, seed: int) -> Path:
        return self.pair_dir(pair) / seed_dir_name(seed)

    # metrics, plots, reports --------------------------------------------------------------
    @property
    def metrics_dir(self) -> Path:
        return self.root / "metrics"

    @property
    def params_check(self) -> Path:
        """The params stage's mark that params.yaml passed its check (every stage depends on it)."""
        return self.metrics_dir / PARAMS_CHECK_FILE

    @property
    def preprocess_metrics(self) -> Path:
        return self.metrics_dir / PREPROCESS_METRICS_FILE

    @property
    def data_metrics(self) -> Path:
        return self.metrics_dir / DATA_METRICS_FILE

    def autoencoder_metrics(self, kind: str) -> Path:
        return self.metrics_dir / "autoencoder" / json_file(kind)

    def reward_metrics(self, name: str) -> Path:
        return self.metrics_dir / REWARD_METRICS_DIR / json_file(name)

    def reward_plot(self, name: str) -> Path:
        return self.root / "plots" / "reward" / tsv_file(name)

    @property
    def pretrain_metrics(self) -> Path:
        return self.metrics_dir / PRETRAIN_METRICS_FILE

    @property
    def transfer_metrics(self) -> Path:
        """The transfer stage's scores of the reward models on the held-out domain's pairs."""
        return self.metrics_dir / TRANSFER_METRICS_FILE

    def train_metrics(self, pair: str) -> Path:
        return self.metrics_dir / "train" / json_file(pair)

    @property
    def eval_dir(self) -> Path:
        """Every evaluate@ and baseline@ stage's result, one file per pair or baseline."""
        return self.metrics_dir / EVAL_DIR

    def eval_metrics(self, name: str) -> Path:
        return self.eval_dir / json_file(name)

    @property
    def dialogues_dir(self) -> Path:
        """Every evaluate@ and baseline@ stage's per-dialogue table (dpwa_cli/failures/table.py)."""
        return self.metrics_dir / DIALOGUES_DIR

    def dialogue_table(self, name: str) -> Path:
        return self.dialogues_dir / table_file(name)

    @property
    def reports_dir(self) -> Path:
        return self.root / "reports"

    @property
    def judges(self) -> Path:
        """The external judges' results (``tools/judge.py``), read by the report."""
        return self.reports_dir / JUDGES_FILE

    @property
    def adhoc_dir(self) -> Path:
        """Where ``dpwa train`` with explicit seeds/frames trains, outside every DVC output."""
        return self.root / "runs" / "adhoc"


def judged_model(agent: str, root: Path) -> Path | None:
    """The model file a judge agent name plays in the project at ``root`` (``tools/judge.py``,
    ``reports/judges.json``): the warm start for :data:`WARM_START`, a training output's best
    checkpoint for ``models/policy/<pair>/seed<k>``, the file itself for a policy ``.pt`` path;
    None for the rule policy, which has no model."""
    if agent == RULE_AGENT:
        return None
    path = Layout(root).warm_start if agent == WARM_START else Path(root) / agent
    return path / BEST_FILE if path.is_dir() else path


def find_project(start: str | Path) -> Path | None:
    """The dpwa project holding ``start``: it or its nearest parent with a ``dvc.yaml``; None
    outside a project. Front ends use it to find the project of a path or working directory."""
    here = Path(start).resolve()
    for d in (here, *here.parents):
        if (d / "dvc.yaml").is_file():
            return d
    return None


def rel(path: Path, root: Path) -> str:
    """``path`` relative to the project ``root``, as messages name artifacts."""
    try:
        return Path(path).relative_to(root).as_posix()
    except ValueError:
        return Path(path).as_posix()


#: a layout rooted at ".": its paths are the project-relative names that messages, docstrings and
#: ``reports/results.md`` give artifacts (placeholders such as ``<pair>`` in angle brackets)
NAMED = Layout(Path("."))


def named(path: Path) -> str:
    """How a message names one of :data:`NAMED`'s paths: ``named(NAMED.judges)`` ->
    ``"reports/judges.json"``."""
    return rel(path, NAMED.root)


#: a training output, as messages name it: ``models/policy/<pair>/seed<k>``
SEED_DIR_NAME = named(NAMED.seed_dir("<pair>", "<k>"))  # type: ignore[arg-type]
