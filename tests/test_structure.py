"""The shape of the code base: which package may import which, and how large modules and functions grow.

These guard the whole tree, so they live at the top of `tests/`, beside the packages they read.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PACKAGES = ["contract", "adapters", "skills", "server", "launcher", "cli", "agent_config", "prompts", "export"]
SIMULATORS = {"metaworld", "robosuite", "libero", "mani_skill", "sapien", "mujoco"}

# Which faea packages each package may pull in, directly or not. tool -> session -> worker ->
# adapter runs downward: nothing below the command line imports `faea.cli`, the server never
# imports the launcher (the agents), the adapters import no other faea package. Widening a row is
# a design decision: make it here, on purpose, not by accident in an import.
MAY_IMPORT = {
    "faea.contract": {"faea.contract"},  # the tool contract: everyone reads it, it reads no one
    "faea.adapters": {"faea.adapters", "faea.contract"},
    # The skill library and the scripted agent: an MCP client of the tools, over the contract alone
    # (`faea.skills.tools` is its seam: over MCP for the agent, in-process for the server's skill tier).
    "faea.skills": {"faea.skills", "faea.contract"},
    "faea.agent_config": {"faea.agent_config"},
    "faea.prompts": {"faea.prompts", "faea.adapters", "faea.contract"},
    # The server serves the prompt templates as MCP prompts (`faea.server.mcp.host_features`). Its
    # Gymnasium face `faea.gym` lives in server/gym/ and is one with it (server/gym_env.py, its old name).
    "faea.server": {"faea.server", "faea.gym", "faea.adapters", "faea.contract", "faea.prompts", "faea.skills"},
    "faea.gym": {"faea.gym", "faea.server", "faea.adapters", "faea.contract", "faea.prompts", "faea.skills"},
    "faea.export": {"faea.export", "faea.server", "faea.gym", "faea.adapters", "faea.contract", "faea.skills"},
    # `faea eval` runs LeRobot policies trained on the export's gym layout, in the export's LeRobot
    # environment (`faea.launcher.policies`): the launcher reads the export, never the reverse.
    "faea.launcher": {
        "faea.launcher",
        "faea.export",
        "faea.skills",
        "faea.server",
        "faea.gym",
        "faea.adapters",
        "faea.agent_config",
        "faea.prompts",
        "faea.contract",
    },
    "faea.cli": {f"faea.{p}" for p in PACKAGES} | {"faea.gym"},
}

# Run in a fresh interpreter: import the package, then each of its modules, and say which faea
# packages and which simulators each import brought in first.
_IMPORT_ALL = textwrap.dedent(
    """
    import importlib, json, pkgutil, sys

    def loaded():  # faea.<package> for faea modules, the top-level name for the rest
        return {".".join(n.split(".")[:2]) if n.startswith("faea.") else n.split(".")[0] for n in sys.modules}

    package = sys.argv[1]
    seen, first = set(), {}
    modules = [package] + sorted(
        m.name for m in pkgutil.walk_packages(importlib.import_module(package).__path__, package + ".")
        if not m.name.endswith(".__main__")  # `python -m faea.cli` runs the command
    )
    for name in modules:
        importlib.import_module(name)
        for top in sorted(loaded() - seen):
            first[top] = name
        seen |= set(first)
    # A file, not stdout: export/lerobot_writer.py (a script for LeRobot's environment) takes stdout over.
    with open(sys.argv[2], "w") as out:
        json.dump({"modules": modules, "first": first}, out)
    """
)


def _import_alone(package: str, out: Path) -> dict:
    command = [sys.executable, "-c", _IMPORT_ALL, package, str(out)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(out.read_text())


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_each_package_imports_alone_and_only_what_it_may(package: str, tmp_path: Path):
    report = _import_alone(package, tmp_path / "imports.json")
    assert len(report["modules"]) > 1 or package in ("faea.agent_config", "faea.prompts")
    faea_packages = {top: by for top, by in report["first"].items() if top.startswith("faea.")}
    forbidden = {top: by for top, by in faea_packages.items() if top not in MAY_IMPORT[package]}
    assert not forbidden, f"{package} imports packages it must not (package: first imported by): {forbidden}"
    simulators = {top: by for top, by in report["first"].items() if top in SIMULATORS}
    assert not simulators, f"importing {package} imports simulators (only adapters, when used, may): {simulators}"


def _faea_imports(path: Path) -> set[str]:
    """The faea packages a module's source names in an import, anywhere in it (functions included)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {".".join(name.split(".")[:2]) for name in names if name.startswith("faea.")}
    return found


def test_no_module_imports_what_its_package_may_not_even_inside_a_function():
    # The import test above sees what importing a module brings; an import inside a function runs
    # only when called, so the source is read too: no arrow runs back up, deferred or not.
    problems = []
    for package in PACKAGES:
        allowed = MAY_IMPORT[f"faea.{package}"]
        for path in sorted((ROOT / package).rglob("*.py")):
            if forbidden := _faea_imports(path) - allowed:
                problems.append(f"{path.relative_to(ROOT)} imports {sorted(forbidden)}")
    assert not problems, "imports against the package table (MAY_IMPORT):\n" + "\n".join(problems)


# --- inside faea.server: roles, and the process boundary -----------------------------------------

# Each role of server/ (a subpackage, or a shared module at its root) and the roles it may import
# (docs/architecture.md). The process boundary is the rule: the child side (what runs in the
# simulator's process) imports neither the MCP SDK nor the session; the MCP face reaches the simulator
# only through the session (never the worker or the child); the session knows no face.
SHARED = {"protocol", "replies", "observation", "images", "files", "atomic"}  # both sides of the pipe read these
SERVER_MAY_IMPORT = {
    "protocol": SHARED,
    "replies": SHARED,
    "observation": SHARED,
    "images": SHARED,
    "files": SHARED,
    "atomic": {"atomic"},
    "child": {"child"} | SHARED,
    "worker": {"worker"} | SHARED,
    "session": {"session", "worker"} | SHARED,
    "live": {"live", "session", "worker", "http"} | SHARED,
    "mcp": {"mcp", "session", "live"} | SHARED,
    "http": {"http", "mcp", "session", "live"} | SHARED,
    "replay": {"replay", "session", "worker"} | SHARED,
    # `faea.gym` (server/gym/), the Gymnasium face; gym_env and gym_checks are its old names.
    "gym": {"gym", "session", "worker"} | SHARED,
    "gym_env": {"gym_env"} | SHARED,
    "gym_checks": {"gym_checks"} | SHARED,
}
# Web and MCP libraries belong to the faces: the session, the worker and the child stay plain Python.
FACE_LIBRARIES = {"mcp", "mcp_types", "starlette", "uvicorn", "sse_starlette"}
FACES = {"mcp", "http", "live"}


def server_role(path: Path, server: Path) -> str:
    """The role of a module of server/: its subpackage, or (at the root) its own name."""
    parts = path.relative_to(server).parts
    return parts[0] if len(parts) > 1 else path.stem


def server_role_violations(server: Path) -> list[str]:
    """Every import in server/ (functions included) against `SERVER_MAY_IMPORT` and `FACE_LIBRARIES`."""
    problems = []
    for path in sorted(server.rglob("*.py")):
        role = server_role(path, server)
        if path.name == "__init__.py" and path.parent == server:
            continue
        allowed = SERVER_MAY_IMPORT.get(role)
        if allowed is None:
            problems.append(f"{path.relative_to(server)}: role {role!r} has no row in SERVER_MAY_IMPORT")
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == "faea.server":
                names = [f"faea.server.{alias.name}" for alias in node.names]  # `from faea.server import protocol`
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                parts = name.split(".")
                if parts[:2] == ["faea", "server"] and len(parts) > 2 and parts[2] not in allowed:
                    problems.append(f"{path.relative_to(server)} ({role}) imports {name}")
                if parts[0] in FACE_LIBRARIES and role not in FACES:
                    problems.append(f"{path.relative_to(server)} ({role}) imports {name}, a face's library")
    return sorted(set(problems))


def test_each_role_of_the_server_imports_only_what_it_may():
    problems = server_role_violations(ROOT / "server")
    assert not problems, "imports against the server's roles (SERVER_MAY_IMPORT):\n" + "\n".join(problems)


def test_a_child_that_imports_the_mcp_sdk_or_the_session_is_caught(tmp_path: Path):
    server = tmp_path / "server"
    (server / "child").mkdir(parents=True)
    (server / "child" / "planted.py").write_text(
        "def leak():\n    import mcp.types\n    from faea.server.session.session import SimSession\n"
        "    from faea.server.mcp import tools\n"
    )
    (server / "mcp").mkdir()
    (server / "mcp" / "reach.py").write_text("from faea.server.worker.handle import Worker\n")
    problems = server_role_violations(server)
    assert problems == [
        "child/planted.py (child) imports faea.server.mcp",
        "child/planted.py (child) imports faea.server.session.session",
        "child/planted.py (child) imports mcp.types, a face's library",
        "mcp/reach.py (mcp) imports faea.server.worker.handle",
    ], problems


# Only the scripted agent's MetaWorld strategy needs a simulator package outside a worker: it runs
# MetaWorld's own expert policies (`metaworld.policies`) in the agent's process, which the issue
# keeps (docs/metaworld.md). Importing metaworld brings MuJoCo with it. Nothing else may.
STRATEGY_SIMULATORS = {"metaworld": {"metaworld", "mujoco"}}
STRATEGY_TASKS = {
    "fake": "pick-place",
    "metaworld": "pick-place-v3",
    "libero": "libero_object/0",
    "robosuite": "Lift",
    "maniskill": "PickCube-v1",
}
_BUILD_STRATEGY = textwrap.dedent(
    """
    import importlib, json, pkgutil, sys
    import faea.skills as strategies

    SIMULATORS = set(sys.argv[3].split(","))
    def simulators():
        return sorted({n.split(".")[0] for n in sys.modules} & SIMULATORS)

    for module in pkgutil.iter_modules(strategies.__path__, "faea.skills."):
        importlib.import_module(module.name)
    at_import = simulators()
    strategy = strategies.strategy_for(sys.argv[1], sys.argv[2])
    print(json.dumps({"at_import": at_import, "built": simulators(), "modules": sorted(sys.modules)}))
    """
)


@pytest.mark.parametrize("benchmark", sorted(STRATEGY_TASKS))
def test_strategies_import_no_simulator_but_the_metaworld_expert(benchmark: str):
    from faea.skills import STRATEGIES

    assert set(STRATEGY_TASKS) == set(STRATEGIES), "a new strategy needs its row in STRATEGY_TASKS"
    done = subprocess.run(
        [sys.executable, "-c", _BUILD_STRATEGY, benchmark, STRATEGY_TASKS[benchmark], ",".join(sorted(SIMULATORS))],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["at_import"] == [], "importing every strategy module must import no simulator"
    assert set(report["built"]) == STRATEGY_SIMULATORS.get(benchmark, set()), report["built"]
    if benchmark == "metaworld":  # the exception is this one path, used for real
        assert "metaworld.policies" in report["modules"]


# What the skill library imports besides the standard library and the faea packages of its row: the
# contract's pydantic, numpy, the MCP client, and (in the MetaWorld expert alone, as above) metaworld.
SKILLS_THIRD_PARTY = {"numpy", "pydantic", "mcp", "typing_extensions"}


def test_the_skill_library_imports_only_the_contract_the_mcp_client_and_numpy():
    stdlib = set(sys.stdlib_module_names)
    problems = []
    for path in sorted((ROOT / "skills").glob("*.py")):
        allowed = SKILLS_THIRD_PARTY | ({"metaworld"} if path.name == "metaworld.py" else set())
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                faea = ".".join(name.split(".")[:2]) in MAY_IMPORT["faea.skills"]
                if top not in stdlib and top not in allowed and not faea:
                    problems.append(f"skills/{path.name} imports {name}")
    assert not problems, "\n".join(problems)


# --- size --------------------------------------------------------------------------------------

MAX_MODULE_LINES = 400
MAX_SERVER_MODULE_LINES = 300  # server/'s modules, split by role, each fits in a head
MAX_FUNCTION_LINES = 60
# Today's offenders and their sizes (lines) when this test was written. Each may shrink, never
# grow; one brought under the limit must leave the list (so it cannot grow back unnoticed), and no
# new one may appear. Splitting them is issue 9's structure work, not this test's.
MODULE_ALLOWANCE: dict[str, int] = {}
FUNCTION_ALLOWANCE = {
    "launcher/run.py::run_task": 67,
}


def _functions(tree: ast.AST, prefix: str = "") -> list[tuple[str, int]]:
    """(qualified name, lines from `def` to its last line) of every function, nested ones too."""
    found = []
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            name = prefix + node.name
            found.append((name, node.end_lineno - node.lineno + 1))
            found += _functions(node, name + ".")
        elif isinstance(node, ast.ClassDef):
            found += _functions(node, prefix + node.name + ".")
        else:
            found += _functions(node, prefix)
    return found


def measure() -> tuple[dict[str, int], dict[str, int]]:
    """Modules over `MAX_MODULE_LINES` (`MAX_SERVER_MODULE_LINES` in server/) and functions over `MAX_FUNCTION_LINES`, with their sizes."""
    modules, functions = {}, {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text()
            relative = path.relative_to(ROOT).as_posix()
            if len(text.splitlines()) > module_limit(relative):
                modules[relative] = len(text.splitlines())
            for name, lines in _functions(ast.parse(text, filename=relative)):
                if lines > MAX_FUNCTION_LINES:
                    functions[f"{relative}::{name}"] = lines
    return modules, functions


def module_limit(relative: str) -> int:
    return MAX_SERVER_MODULE_LINES if relative.startswith("server/") else MAX_MODULE_LINES


def _over_allowance(measured: dict[str, int], allowance: dict[str, int], limit: Callable[[str], int]) -> list[str]:
    problems = [
        f"{name}: {size} lines (limit {limit(name)}"
        + (f", allowed {allowance[name]} today)" if name in allowance else ")")
        for name, size in sorted(measured.items())
        if size > allowance.get(name, limit(name))
    ]
    problems += [
        f"{name}: now within the limit; remove it from the allow-list" for name in allowance if name not in measured
    ]
    return problems


def test_no_module_or_function_grows_past_its_size():
    modules, functions = measure()
    print("modules over the limit:", json.dumps(modules, indent=1))
    print("functions over the limit:", json.dumps(functions, indent=1))
    problems = _over_allowance(modules, MODULE_ALLOWANCE, module_limit)
    problems += _over_allowance(functions, FUNCTION_ALLOWANCE, lambda _: MAX_FUNCTION_LINES)
    assert not problems, (
        "split these (docs/architecture.md: modules under ~400 lines, ~300 in server/, functions under ~60):\n"
        + "\n".join(problems)
    )


# --- what is written to disk ---------------------------------------------------------------------

# A JSON file is written through `faea.server.files.write_json` (a temp file, then `os.replace`): a
# reader, or a crash halfway, never sees half of one. Only that module writes JSON text to a file itself.
ATOMIC_JSON = "server/files.py"


def _dumps_json(node: ast.AST) -> bool:
    return any(
        isinstance(n, ast.Call)
        and isinstance(n.func, ast.Attribute)
        and n.func.attr == "dumps"
        and isinstance(n.func.value, ast.Name)
        and n.func.value.id == "json"
        for n in ast.walk(node)
    )


def json_text_writes(root: Path, folders: list[str]) -> list[str]:
    """Every ``path.write_text(json.dumps(...))`` (``+ "\\n"`` or not) under `folders`, as ``file:line``."""
    found = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            relative = path.relative_to(root).as_posix()
            if relative == ATOMIC_JSON:
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                is_write = isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                if is_write and node.func.attr == "write_text" and node.args and _dumps_json(node.args[0]):
                    found.append(f"{relative}:{node.lineno}")
    return found


def test_json_files_are_written_atomically():
    found = json_text_writes(ROOT, [*PACKAGES, "bench"])
    assert not found, "write these with faea.server.files.write_json (atomic):\n" + "\n".join(found)


def test_a_json_file_written_in_place_is_caught(tmp_path: Path):
    (tmp_path / "server").mkdir()
    (tmp_path / "server" / "files.py").write_text('import json\nPATH.write_text(json.dumps({}) + "\\n")\n')
    (tmp_path / "export").mkdir()
    (tmp_path / "export" / "planted.py").write_text(
        "import json\n"
        'OUT.write_text("# a table\\n")\n'
        'OUT.write_text(json.dumps({"a": 1}, indent=2) + "\\n")\n'
        "def later(folder):\n    (folder / 'b.json').write_text(json.dumps([]))\n"
    )
    assert json_text_writes(tmp_path, ["server", "export"]) == ["export/planted.py:3", "export/planted.py:5"]


# --- bench/ ---------------------------------------------------------------------------------------

# The benchmarks are scripts, not a package: they measure each layer directly (an adapter's steps, a
# session, the worker pool, the launcher's runs, the export), and run the command line as a
# subprocess (`python -m faea.cli`), never import it. They import no tests: what both need is shipped
# (`faea.launcher.offline`: the hosts' offline model APIs, a served HTTP server) or lives in bench/.
BENCH_MAY_IMPORT = {
    "faea.adapters",
    "faea.agent_config",
    "faea.contract",
    "faea.export",
    "faea.launcher",
    "faea.server",
    "faea.skills",
}
# Today's benches on test helpers, and what they use. Each may only leave the list (then remove it).
BENCH_IMPORTS_TESTS_TODAY: set[str] = set()


def _imports_tests(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text())):
        names = [alias.name for alias in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        if any(name.split(".")[0] == "tests" for name in names):
            return True
    return False


def bench_import_problems(root: Path, imports_tests_today: set[str]) -> list[str]:
    """bench/*.py against `BENCH_MAY_IMPORT`, and every import of `tests` (functions included)."""
    problems = []
    for path in sorted((root / "bench").glob("*.py")):
        relative = path.relative_to(root).as_posix()
        if forbidden := _faea_imports(path) - BENCH_MAY_IMPORT:
            problems.append(f"{relative} imports {sorted(forbidden)}")
        if _imports_tests(path) and relative not in imports_tests_today:
            problems.append(f"{relative} imports tests")
        elif not _imports_tests(path) and relative in imports_tests_today:
            problems.append(f"{relative} imports no tests now; remove it from BENCH_IMPORTS_TESTS_TODAY")
    return problems


def test_bench_imports_only_its_row_and_no_tests():
    problems = bench_import_problems(ROOT, BENCH_IMPORTS_TESTS_TODAY)
    assert not problems, "imports against bench's row (BENCH_MAY_IMPORT):\n" + "\n".join(problems)


def test_a_bench_on_a_test_helper_or_the_cli_is_caught(tmp_path: Path):
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / "fine.py").write_text("from faea.launcher.offline.messages import GoalModel\n")
    (tmp_path / "bench" / "helper.py").write_text("def main():\n    from tests.launcher.hosts import offline\n")
    (tmp_path / "bench" / "cli.py").write_text("import tests\nfrom faea.cli.main import main\n")
    (tmp_path / "bench" / "mended.py").write_text("import json\n")
    assert bench_import_problems(tmp_path, {"bench/mended.py"}) == [
        "bench/cli.py imports ['faea.cli']",
        "bench/cli.py imports tests",
        "bench/helper.py imports tests",
        "bench/mended.py imports no tests now; remove it from BENCH_IMPORTS_TESTS_TODAY",
    ]


# --- no circles between modules -----------------------------------------------------------------

# No faea module imports, directly or not, one that imports it back: not at the top, not deferred into
# a function (a deferred import that closes a circle is a circle put off, not broken). What two
# modules share goes to a third below both (e.g. `launcher/report_columns.py`).


def faea_modules(root: Path, packages: list[str]) -> dict[str, Path]:
    """faea.<package>.<module> (a package's own name for its __init__.py) -> its file."""
    found = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root / package).with_suffix("").parts
            found[".".join(["faea", package, *parts[: -1 if parts[-1] == "__init__" else None]])] = path
    return found


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Each module -> the faea modules it imports anywhere in it (`from package import module` is the
    module; `from package import name` the package)."""
    graph = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [
                    f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules else node.module
                    for a in node.names
                ]
            else:
                continue
            for target in names:
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    targets.add(target)
        graph[name] = targets
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The graph's circles: each set of two or more modules that reach one another (Tarjan's strongly
    connected components, iterative), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        while work:
            node, edges = work[-1]
            for target in edges:
                if target not in index:
                    index[target] = low[target] = len(index)
                    stack.append(target)
                    work.append((target, iter(sorted(graph[target]))))
                    break
                if target in stack:
                    low[node] = min(low[node], index[target])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    circle = stack[stack.index(node) :]
                    del stack[stack.index(node) :]
                    if len(circle) > 1:
                        circles.append(sorted(circle))
    return sorted(circles)


def test_no_faea_modules_import_each_other_in_a_circle():
    circles = import_circles(import_graph(faea_modules(ROOT, PACKAGES)))
    assert not circles, "modules that import each other (move what they share below both):\n" + "\n".join(
        " <-> ".join(circle) for circle in circles
    )


def test_a_planted_circle_is_caught(tmp_path: Path):
    (tmp_path / "launcher").mkdir()
    files = {
        "__init__.py": "",
        "page.py": "from faea.launcher.table import COLUMNS\n",
        "table.py": "import json\n\ndef write():\n    from faea.launcher import page\n",
        "columns.py": "from faea.launcher import table\n",  # reaches the circle, is not in it
        "one.py": "from faea.launcher.two import b\n",
        "two.py": "import faea.launcher.three\n",
        "three.py": "from faea.launcher import one\n",
    }
    for name, text in files.items():
        (tmp_path / "launcher" / name).write_text(text)
    graph = import_graph(faea_modules(tmp_path, ["launcher"]))
    assert import_circles(graph) == [
        ["faea.launcher.one", "faea.launcher.three", "faea.launcher.two"],
        ["faea.launcher.page", "faea.launcher.table"],
    ]
