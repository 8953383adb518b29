"""A pytest plugin (installed with cbca): ``pytest scenarios/`` runs every scenario file as a test.

A ``.toml`` file is collected only if it is a cbca scenario (it has ``schema`` and
``[[agents]]``), so ``pyproject.toml`` and other TOML files are left alone, and only from the
paths given on the command line: a plain ``pytest`` that runs a project's ``testpaths`` (cbca's
own ``tests/``) collects no scenario files, so its test run is unchanged. Each file is one
test item named after the scenario; ``-k`` selects by that name (or the file's stem), ``-x``
stops at the first failure, ``--junitxml`` reports one test case per scenario with the
minimum distance, its time and r as properties. A scenario passes when it meets its
expectation (``cbca run`` exit 0 for that file); a failure prints the same explanation as
``cbca run`` (which check failed, by how much, when; why it is not guaranteed).

Runs never record (pass ``--cbca-out DIR`` to write the recordings). Importing this module is
cheap (no numba, no rerun): the project's own test run does not pay for it. On a cold numba
cache (a CI machine's first run), the first scenario item compiles the step loops that the
selected items run before it runs, as ``cbca run`` does (cbca.run.warm: on two cores the
compile is shared with a helper process), instead of each loop inside the first run that
needs it.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("cbca", "cbca scenarios")
    group.addoption(
        "--cbca-out",
        default=None,
        metavar="DIR",
        help="write a Rerun recording of each scenario file collected into DIR",
    )
    parser.addini(
        "cbca_scenarios",
        type="bool",
        default=True,
        help="collect cbca scenario files (*.toml with schema and [[agents]]) as tests",
    )


def pytest_configure(config: pytest.Config) -> None:
    # pytest rewrites the asserts of every module of a distribution with a pytest11 entry
    # point; cbca's own modules are not tests: import them as they are
    hook = getattr(config.pluginmanager, "rewrite_hook", None)
    must = getattr(hook, "_must_rewrite", None)
    if isinstance(must, set):
        must.discard("cbca")


def _scenario_doc(path: Path) -> dict | None:
    """The parsed file if it looks like a scenario (a broken one is collected too, to fail
    with its error), else None."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        # collected only if it says it is one: a broken scenario must fail, not vanish
        text = data.decode("utf-8", "replace")
        return {} if "[[agents]]" in text and "schema" in text else None
    if isinstance(doc.get("agents"), list) and ("schema" in doc or "schema_version" in doc):
        return doc
    return None


def _from_testpaths(config: pytest.Config) -> bool:
    """Whether this run collects the configured ``testpaths`` (a plain ``pytest`` in a
    project): then scenario files are left to the project's own tests."""
    source = getattr(config, "args_source", None)
    return source is not None and source == pytest.Config.ArgsSource.TESTPATHS


def pytest_collect_file(file_path: Path, parent: pytest.Collector):
    if file_path.suffix != ".toml":
        return None
    config = parent.config
    if not config.getini("cbca_scenarios") or _from_testpaths(config):
        return None
    doc = _scenario_doc(file_path)
    if doc is None:
        return None
    return ScenarioFile.from_parent(parent, path=file_path, doc=doc)


class ScenarioFile(pytest.File):
    """One scenario file: one test item."""

    def __init__(self, *, doc: dict, **kw):
        super().__init__(**kw)
        self.doc = doc

    def collect(self):
        from cbca.output import safe

        name = self.doc.get("name")
        name = safe(name) if isinstance(name, str) and name else self.path.stem
        item = ScenarioItem.from_parent(self, name=name)
        item.extra_keyword_matches.add(self.path.stem)
        yield item


class ScenarioFailed(Exception):
    """A scenario that did not meet its expectation (or could not run)."""

    def __init__(self, outcome):
        super().__init__(outcome.file)
        self.outcome = outcome


#: Whether this session's scenario items have had their warm-up (config.stash).
_WARMED = pytest.StashKey[bool]()


def _warm_up(session: pytest.Session) -> None:
    """Compile the step loops that the session's scenario items run, when one of them is
    not compiled yet (once per session; what ``cbca run`` does before its first file). A
    warm-up that fails leaves the compile to the runs, which report what goes wrong."""
    from cbca import run as runner

    paths = [str(item.path) for item in session.items if isinstance(item, ScenarioItem)]
    loops = runner.cold_loops(paths)
    if loops:
        from cbca.output import Progress

        _say(session.config, f"cbca: {Progress.COMPILING}")
        try:
            runner.warm_up(loops)
        except Exception:  # noqa: BLE001, S110 - see the docstring
            pass


def _say(config: pytest.Config, line: str) -> None:
    """A line on pytest's terminal, past its output capture (a long step is not a hang)."""
    import contextlib

    reporter = config.pluginmanager.get_plugin("terminalreporter")
    capture = config.pluginmanager.get_plugin("capturemanager")
    if reporter is None:
        return
    with capture.global_and_fixture_disabled() if capture else contextlib.nullcontext():
        reporter.write_line(line)


class ScenarioItem(pytest.Item):
    def runtest(self) -> None:
        from cbca.run import RunOptions, run_file

        if not self.config.stash.get(_WARMED, False):
            self.config.stash[_WARMED] = True
            _warm_up(self.session)
        out = self.config.getoption("--cbca-out")
        o = run_file(str(self.path), RunOptions(record=out is not None, out_dir=out or "."))
        r = o.report
        if r is not None:
            for key in ("min_distance", "min_distance_time", "r", "guaranteed"):
                self.user_properties.append((key, r.get(key)))
        if o.status != "ran" or not o.passed:
            raise ScenarioFailed(o)

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, ScenarioFailed):
            from cbca.output import explanation_text

            return explanation_text(excinfo.value.outcome)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return self.path, None, f"cbca scenario {self.name}"
