"""The ``>>>`` examples in the package's docstrings run as printed, and what the docstrings cite exists.

Every module of ``areapo_torchrl`` is searched (a module that gains an example is tested without a list to update);
the public classes and functions below must carry one. The docs build (``mkdocs build --strict``) checks the links of
the pages; the docstrings and configs cite ``docs/<page>.md#<section>`` as text, which is checked here.
"""

from __future__ import annotations

import doctest
import importlib
import re
import unicodedata
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "areapo_torchrl"
MODULES = sorted(
    ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
    for path in PACKAGE.rglob("*.py")
)
# public API that must show how it is used (looked up where users import it from)
MUST_HAVE_EXAMPLES = [
    "areapo_torchrl.envs.DoublePendulumEnv",
    "areapo_torchrl.envs.make_training_env",
    "areapo_torchrl.transforms.AngleEncoding",
    "areapo_torchrl.transforms.VelocityNormalization",
    "areapo_torchrl.transforms.GaussianReset",
    "areapo_torchrl.transforms.BernoulliTruncation",
    "areapo_torchrl.transforms.QuadraticCostReward",
    "areapo_torchrl.transforms.UptimeBonus",
    "areapo_torchrl.transforms.RunningObservationNorm",
    "areapo_torchrl.transforms.PlantRandomization",
    "areapo_torchrl.objectives.AREntropyGAE",
    "areapo_torchrl.objectives.AREAPOLoss",
    "areapo_torchrl.modules.make_actor",
    "areapo_torchrl.modules.make_critic",
    "areapo_torchrl.evaluation.PolicyController",
    "areapo_torchrl.evaluation.load_controller",
    "areapo_torchrl.evaluation.evaluate",
    "areapo_torchrl.evaluation.DisturbanceSchedule.official",
]
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


@pytest.fixture
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.mark.parametrize("module_name", MODULES)
def test_docstring_examples_run(module_name, one_thread):
    module = importlib.import_module(module_name)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for test in doctest.DocTestFinder(exclude_empty=True).find(module, module_name):
        if test.examples:
            runner.run(test)
    assert runner.failures == 0, f"{runner.failures} docstring example(s) of {module_name} failed (output above)"


@pytest.mark.parametrize("name", MUST_HAVE_EXAMPLES)
def test_public_api_has_an_example(name):
    module_name, *attributes = name.split(".")
    obj = importlib.import_module(module_name)
    for i, attribute in enumerate(attributes):
        try:
            obj = importlib.import_module(".".join([module_name, *attributes[: i + 1]]))
        except ModuleNotFoundError:
            obj = getattr(obj, attribute)
    assert ">>>" in (obj.__doc__ or ""), f"{name} has no >>> example in its docstring"


def _slug(heading: str) -> str:
    """The anchor Python-Markdown's toc extension (mkdocs' default) gives a heading."""
    text = unicodedata.normalize("NFKD", heading).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def _anchors(page: Path) -> set[str]:
    anchors, fenced = set(), False
    for line in page.read_text().splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (match := re.match(r"#{1,6} (.+)", line)):
            anchors.add(_slug(match.group(1)))
    return anchors


def test_cited_docs_pages_and_sections_exist():
    cited = re.compile(r"docs/([\w/-]+\.md)(?:#([\w-]+))?")
    sources = [*PACKAGE.rglob("*.py"), *(ROOT / "configs").rglob("*.yaml"), *(ROOT / "recipes").glob("*.py"),
               *(ROOT / "benchmarks").glob("*.py"), *(ROOT / "examples").glob("*.py")]
    problems = []
    for source in sources:
        for match in cited.finditer(source.read_text()):
            page, anchor = ROOT / "docs" / match.group(1), match.group(2)
            where = f"{source.relative_to(ROOT)} cites {match.group(0)}"
            if not page.is_file():
                problems.append(f"{where}: no such page")
            elif anchor and anchor not in _anchors(page):
                problems.append(f"{where}: no such section (has {sorted(_anchors(page))})")
    assert not problems, "\n".join(problems)
