"""The package's shape (DESIGN.md): no import cycle, no source file over 600 lines, no private attribute of one
class read from another module. Static checks over src/densesusp (the AST of every module, lazy imports in
functions included)."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
PACKAGE = SRC / "densesusp"


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(SRC).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, known) -> set[str]:
    """The package modules ``name`` imports (anywhere in the file)."""
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            base = here[: len(here) - node.level + 1] if node.level else []
            mod = ".".join(base + (node.module.split(".") if node.module else []))
            for a in node.names:
                if f"{mod}.{a.name}" in known:
                    out.add(f"{mod}.{a.name}")  # a submodule
                elif mod in known:
                    out.add(mod)
    out.discard(name)
    return out


def import_graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def find_cycle(graph):
    state = {}

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt, stack)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node, [])
            if found:
                return found
    return None


def test_the_checker_sees_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
    graph = import_graph()
    assert "densesusp.engines.native.forces.pair" in graph["densesusp.engines.native.forces.compute"]


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle)


def test_no_source_file_over_600_lines():
    long = {str(p.relative_to(SRC)): n for p in PACKAGE.rglob("*.py") if (n := len(p.read_text().splitlines())) > 600}
    assert not long, long


def private_reads(path: Path) -> list[str]:
    """``obj._name`` where obj is not ``self``/``cls`` and ``_name`` is not defined in this file."""
    tree = ast.parse(path.read_text())
    defined = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            defined.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            defined.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
    out = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
                and node.attr not in defined):
            out.append(f"{path.relative_to(SRC)}:{node.lineno} .{node.attr}")
    return out


KNOWN_PRIVATE_READS: set[str] = set()  # none left: the frame cache is read through Frame.cached


def test_no_private_attribute_read_from_another_module():
    found = [hit for p in PACKAGE.rglob("*.py") for hit in private_reads(p)
             if f"{hit.split(':')[0]} {hit.split()[-1]}" not in KNOWN_PRIVATE_READS]
    assert not found, found


FORCE_OWNER = PACKAGE / "engines" / "native" / "forces" / "compute.py"


def _is_forces(node, aliases) -> bool:
    """``forces``, ``<anything>.forces`` or a name bound to one of them."""
    return ((isinstance(node, ast.Name) and (node.id == "forces" or node.id in aliases))
            or (isinstance(node, ast.Attribute) and node.attr == "forces"))


def _pairs(target, value):
    """(target, value) of an assignment, tuple unpacking ``a, b = x, y`` split."""
    if isinstance(target, ast.Tuple) and isinstance(value, ast.Tuple) and len(target.elts) == len(value.elts):
        for t, v in zip(target.elts, value.elts):
            yield from _pairs(t, v)
    else:
        yield target, value


def force_writes(source: str, label: str = "") -> list[str]:
    """Writes into a force object (``ForceComputation``) from code outside its module: ``X.field = ...``,
    ``X.field[...] = ...``, ``X.field += ...`` and ``setattr(X, ...)``, X being ``forces``, ``<obj>.forces`` or a
    name bound to one (``f = self.forces``)."""
    tree = ast.parse(source)
    aliases: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                for t, v in _pairs(target, node.value):
                    if isinstance(t, ast.Name) and _is_forces(v, set()):
                        aliases.add(t.id)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            targets = [t for target in node.targets for t, _ in _pairs(target, node.value)]
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("setattr", "delattr")
              and node.args and _is_forces(node.args[0], aliases)):
            out.append(f"{label}:{node.lineno} {node.func.id}")
            continue
        else:
            continue
        for t in targets:
            base = t
            while isinstance(base, ast.Subscript):
                base = base.value
            if isinstance(base, ast.Attribute) and _is_forces(base.value, aliases):
                out.append(f"{label}:{node.lineno} .{base.attr}")
    return out


def test_the_checker_sees_writes_into_a_force_object():
    bad = ("def step(self):\n    f = self.forces\n    f.rate = 0.0\n    f.last_virial[0] += 1\n"
           "    self.forces.dt = 1e-4\n    g, dt = self.forces, 1.0\n    g.tags = None\n    setattr(f, 'kT', 1)\n")
    assert [hit.split()[-1] for hit in force_writes(bad)] == [".rate", ".last_virial", ".dt", ".tags", "setattr"]
    assert force_writes("def step(self):\n    self.forces = forces\n    f = self.forces\n    f.compute(s, 1)\n") == []


def test_no_module_outside_the_force_computation_writes_its_fields():
    """The integrators and the engine pass rate, Δt and velocities to ``ForceComputation.compute`` and get a
    ``ForceResult``; nothing else sets a field of the force object (engines/native/forces/compute.py)."""
    found = [hit for p in PACKAGE.rglob("*.py") if p != FORCE_OWNER
             for hit in force_writes(p.read_text(), str(p.relative_to(SRC)))]
    assert not found, found


# the LAMMPS deck commands are the LAMMPS engine's own (lammps-deck writes its input file)
ENGINE_NAME_CHECKS_ALLOWED = {"densesusp/lammps_deck.py:write_deck", "densesusp/cli.py:cmd_lammps_deck"}


def engine_name_checks(source: str, label: str = "") -> list[str]:
    """Comparisons of ``<obj>.engine`` with a string (``run.engine == "native"``, ``in ("native", ...)``), as
    ``label:function`` (``label:`` at module level)."""
    tree = ast.parse(source)
    where = {}
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                where.setdefault(id(node), fn.name)  # the outermost function (walk goes outer first)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            names = any(isinstance(s, ast.Attribute) and s.attr == "engine" for s in sides)
            literal = any(isinstance(s, ast.Constant) and isinstance(s.value, str)
                          or isinstance(s, (ast.Tuple, ast.List, ast.Set)) and s.elts
                          and all(isinstance(e, ast.Constant) and isinstance(e.value, str) for e in s.elts)
                          for s in sides)
            if names and literal:
                out.append(f"{label}:{where.get(id(node), '')}")
    return out


def test_the_checker_sees_an_engine_name_check():
    assert len(engine_name_checks('if r.engine == "native":\n    pass\nok = cfg.run.engine in ("a", "b")\n')) == 2
    assert engine_name_checks("if capabilities(r.engine).ranks:\n    pass\nx = r.engine == other\n") == []


def test_what_an_engine_can_do_is_asked_of_the_registry_not_its_name():
    """Config validation, the run, the sweep and the CLI ask ``densesusp.registry`` for the engine's capabilities
    (shear modes, friction, stoppable, threads, ranks, compiles), so a plug-in engine gets the same checks."""
    found = [hit for p in PACKAGE.rglob("*.py") for hit in engine_name_checks(p.read_text(), str(p.relative_to(SRC)))
             if hit not in ENGINE_NAME_CHECKS_ALLOWED]
    assert not found, found


def run_directory_names() -> tuple[set[str], set[str]]:
    """The file names (``thermo.csv``, ...) and the directory names (``points``, ...) that schema.py gives."""
    import densesusp.schema as schema

    values = {v for k, v in vars(schema).items() if k.isupper() and isinstance(v, str)}
    dirs = {schema.SWEEP_POINTS, schema.SWEEP_PREPARED, schema.SWEEP_JOBS, schema.ANALYSIS}
    return {v for v in values if "." in v and "/" not in v and not v.startswith(".")}, dirs


def file_name_literals(source: str, label: str = "") -> list[str]:
    """String literals that spell a run directory's file (docstrings excepted; prose in a message may name one):
    a literal that is a file name or starts with one (``"prepared.gsd.tmp"``) or with ``/`` and one
    (``f"{d}/checkpoint.npz"``), and a directory name joined with ``/`` (``out / "points"``, ``"points/"``)."""
    files, dirs = run_directory_names()
    tree = ast.parse(source)
    docs = {id(node.body[0].value) for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body
            and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)}
    joined = {id(side) for node in ast.walk(tree) if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)
              for side in (node.left, node.right)}
    out = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Constant) and isinstance(node.value, str)) or id(node) in docs:
            continue
        v = node.value
        spelled = any(v == f or v.startswith((f + ".", "/" + f)) for f in files) or any(
            v.startswith(d + "/") or (v == d and id(node) in joined) for d in dirs)
        if spelled:
            out.append((node.lineno, node.col_offset, f"{label}:{node.lineno} {v!r}"))
    return [hit for *_, hit in sorted(out)]


def test_the_checker_sees_a_planted_file_name():
    planted = ('"""Reads thermo.csv (a docstring may name it)."""\n'
               'def read(d, out):\n    """config.toml too."""\n    t = d / "thermo.csv"\n'
               '    p = out / "points" / "x"\n    s = f"{d}/checkpoint.npz || echo"\n    q = f"points/{d}"\n'
               '    tmp = "prepared.gsd.tmp"\n    msg = "holds no thermo.csv: give a run directory"\n'
               '    row = {"points": 3}\n')
    assert [hit.split(" ", 1)[1] for hit in file_name_literals(planted)] == [
        "'thermo.csv'", "'points'", "'/checkpoint.npz || echo'", "'points/'", "'prepared.gsd.tmp'"]
    # and on a real module with one literal put back in
    source = (PACKAGE / "report.py").read_text().replace("directory / schema.REPORT", 'directory / "report.html"')
    assert len(file_name_literals(source)) == 1


def test_no_run_directory_file_name_outside_schema():
    """A run (or sweep) directory's files are named once, in schema.py, and read through rundir.RunDirectory."""
    found = [hit for p in PACKAGE.rglob("*.py") if p.name != "schema.py"
             for hit in file_name_literals(p.read_text(), str(p.relative_to(SRC)))]
    assert not found, found


def backend_choices(source: str) -> list[int]:
    """Lines that choose a matplotlib backend (``matplotlib.use(...)``, ``pyplot.switch_backend(...)``)."""
    return [node.lineno for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and (node.func.attr == "switch_backend" or node.func.attr == "use" and isinstance(node.func.value, ast.Name)
                 and node.func.value.id in ("matplotlib", "mpl"))]


def test_no_module_chooses_a_matplotlib_backend():
    """The figures draw on backend-free Figures (plots/canvas.py): importing or plotting never changes the backend
    of the program that uses densesusp (a notebook's inline backend, a desktop's window)."""
    assert backend_choices('import matplotlib\nmatplotlib.use("Agg")\nplt.switch_backend("agg")\nx.use(1)\n') == [2, 3]
    found = [f"{p.relative_to(SRC)}:{n}" for p in PACKAGE.rglob("*.py") for n in backend_choices(p.read_text())]
    assert not found, found
