"""``gymnasium.make("dpwa/MultiWOZ-v0")`` without importing dpwa first (issue 24 item 9): the
package's ``gymnasium.envs`` entry point names a function that registers the env and imports
nothing heavy (no torch), called the way Gymnasium's plugin loader (0.26 to 0.29) calls it: in
the entry point's namespace. Gymnasium 1.x calls no plugins; its ``module:id`` form works instead.
Each check runs in a fresh interpreter, so nothing the test process imported registers the env."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from dpwa_cli.sim import ENV_ID
from tests.helpers import REPO, write_env_artifacts

#: what Gymnasium 0.29's loader does with each entry point of the group, then what it registered
LOAD_AS_GYMNASIUM_DOES = """
import json, sys
from importlib.metadata import entry_points
from gymnasium.envs.registration import namespace, registry
(plugin,) = [p for p in entry_points(group="gymnasium.envs") if p.name == "dpwa"]
with namespace(plugin.name):
    plugin.load()()
spec = registry["ENV_ID"]
print(json.dumps({"value": plugin.value, "entry_point": spec.entry_point,
                  "heavy": sorted(m for m in ("torch", "dpwa_cli.sim.env", "pandas")
                                  if m in sys.modules)}))
""".replace("ENV_ID", ENV_ID)

#: Gymnasium 1.x: the module:id form, after `import gymnasium` alone
MAKE_WITH_MODULE = """
import sys
import gymnasium as gym
env = gym.make("dpwa_cli.sim:ENV_ID", db_dir=sys.argv[1], vocab_path=sys.argv[2],
               goal_split=sys.argv[3])
obs, _ = env.reset(seed=0)
print(int(obs.sum()) > 0)
""".replace("ENV_ID", ENV_ID)


def _fresh(code: str, *args: str) -> str:
    done = subprocess.run([sys.executable, "-c", code, *args], cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1]


def test_pyproject_declares_the_entry_point() -> None:
    text = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    group = text.split('[project.entry-points."gymnasium.envs"]\n', 1)[1].split("\n[", 1)[0]
    assert group.strip() == 'dpwa = "dpwa_cli.sim:register_env"'


def test_the_entry_point_registers_the_env_without_torch() -> None:
    shown = json.loads(_fresh(LOAD_AS_GYMNASIUM_DOES))
    assert shown == {"value": "dpwa_cli.sim:register_env",
                     "entry_point": "dpwa_cli.sim.env:MultiWozEnv", "heavy": []}


def test_gymnasium_makes_the_env_from_its_module_id(tmp_path: Path) -> None:
    db_dir, vocab, split = write_env_artifacts(tmp_path)
    assert _fresh(MAKE_WITH_MODULE, str(db_dir), str(vocab), str(split)) == "True"
