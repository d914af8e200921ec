"""Loading the ``module:attribute`` a scenario names (a Python controller, a callable
path): from the scenario's directory first, then ``sys.path``, then the current one."""

from __future__ import annotations

import importlib
import os
import sys
import threading
from typing import Any

from coopctl.scenario.rules import _Invalid, _rule_target


#: Modules loaded from a scenario's directory (or the current one), by (directory,
#: top-level name), with their file's mtime: each directory's own copy under a private
#: name, so that two scenarios with a ``mylaw.py`` each run their own (one
#: ``sys.modules["mylaw"]`` ran the first one found for both); an edited file is loaded
#: again.
_DIRECTORY_MODULES: dict[tuple[str, str], tuple[Any, int | None]] = {}
#: One lock per (directory, name), taken only while that module loads (a global lock
#: held across a user's import deadlocked against a module that loads another as it
#: loads); _KEY_LOCKS_LOCK guards the table for an instant.
_KEY_LOCKS: dict[tuple[str, str], threading.RLock] = {}
_KEY_LOCKS_LOCK = threading.Lock()


def _module_file(module: Any) -> str | None:
    f = getattr(module, "__file__", None) or next(iter(getattr(module, "__path__", None) or []), None)
    return os.path.realpath(f) if isinstance(f, str) else None


def _module_home(module: Any) -> str | None:
    """The directory a module was imported from (a package's: the one holding it; a
    namespace package's ``__path__`` is its own directory)."""
    f = _module_file(module)
    if f is None:
        return None
    home = os.path.dirname(f)
    if getattr(module, "__path__", None) is not None and not os.path.isdir(f):
        return os.path.dirname(home)
    return home


def _mtime(path: str | None) -> int | None:
    try:
        return os.stat(path).st_mtime_ns if path else None
    except OSError:
        return None


def _library_prefixes() -> tuple[str, ...]:
    import site

    places = {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}
    try:
        places.update(site.getsitepackages())
        places.add(site.getusersitepackages())
    except AttributeError:  # a virtualenv's old site module
        pass
    return tuple(os.path.join(os.path.realpath(p), "") for p in places if p)


def _library_module(module: Any) -> bool:
    """A module of the standard library or an installed package (or a built-in one):
    not one of the user's files."""
    f = _module_file(module)
    return f is None or f.startswith(_library_prefixes())


def _imported_names(origin: str) -> set[str]:
    """The top-level module names a source file imports absolutely (in functions too;
    not under ``if TYPE_CHECKING:``, which never runs)."""
    import ast

    try:
        with open(origin, "rb") as fh:
            tree = ast.parse(fh.read(), origin)
    except (OSError, SyntaxError, ValueError):
        return set()  # its import says what is wrong with it
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for b in node.body for n in ast.walk(b))
    imported = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            imported.update(a.name.partition(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            imported.add(node.module.partition(".")[0])
    return imported


def _sibling_conflict(where: str, top: str, origin: str) -> str | None:
    """Why a module about to load from ``where`` would run another file than the one
    beside it, or None: it imports a module that lies beside it, but the process
    already has a user module of that name from elsewhere (another scenario's directory,
    the current one), and Python keeps one module per name. Read from the file's own
    import statements (those inside functions too)."""
    for name in sorted(_imported_names(origin) - {top}):
        here = os.path.join(where, name)
        beside = here + ".py" if os.path.isfile(here + ".py") else here if os.path.isdir(here) else None
        if beside is None:
            continue
        other = sys.modules.get(name)
        if other is None or _library_module(other) or _module_home(other) == where:
            continue
        mine = os.path.realpath(beside if not os.path.isfile(os.path.join(here, "__init__.py")) else os.path.join(here, "__init__.py"))
        if _module_file(other) == mine:  # the same file, reached through a link
            continue
        return (
            f"{os.path.join(where, os.path.basename(origin))} imports {name!r}, which lies beside it, but this process "
            f"already has a module {name!r} from {_module_file(other)}: Python keeps one module per name, so it would "
            "run that one; rename one of the two (or run these scenarios in separate processes)"
        )
    return None


def _import_from_directory(directory: str, module_name: str) -> Any:
    """``module_name`` imported from ``directory`` alone, or None if it is not there. The
    top-level module or package is loaded under a private name (kept per directory, and
    loaded again when its file changes, from its source); its own imports of modules
    beside it see ``directory`` on ``sys.path`` while it loads, and one that the process
    already has from another file is refused rather than run in its place. A module the
    process already imported from that very directory under its name (a script beside
    the scenario did ``import mylaw``) is that module."""
    import hashlib
    import importlib.machinery
    import importlib.util

    top, _, rest = module_name.partition(".")
    where = os.path.realpath(directory)
    current = sys.modules.get(top)
    if current is not None and _module_home(current) == where:
        return importlib.import_module(module_name)
    with _KEY_LOCKS_LOCK:
        lock = _KEY_LOCKS.setdefault((where, top), threading.RLock())
    with lock:
        found = importlib.machinery.PathFinder.find_spec(top, [where])
        if found is None:
            return None
        cached = _DIRECTORY_MODULES.get((where, top))
        if found.origin is None:
            # A namespace package (a directory without __init__.py): nothing to run,
            # its submodules load through its path.
            if cached is None:
                private = f"_coopctl_scenario_{hashlib.sha1(where.encode()).hexdigest()[:12]}_{top}"
                spec = importlib.machinery.ModuleSpec(private, None, is_package=True)
                spec.submodule_search_locations = list(found.submodule_search_locations or [])
                sys.modules[private] = importlib.util.module_from_spec(spec)
                cached = _DIRECTORY_MODULES[(where, top)] = (sys.modules[private], None)
            return _submodule(cached[0], where, top, rest)
        if cached is not None and cached[1] == _mtime(found.origin):
            module = cached[0]
        else:
            problem = _sibling_conflict(where, top, found.origin) if found.origin.endswith(".py") else None
            if problem is not None:
                raise ImportError(problem, name=top, path=found.origin)
            private = f"_coopctl_scenario_{hashlib.sha1(where.encode()).hexdigest()[:12]}_{top}"
            spec = importlib.util.spec_from_file_location(private, found.origin, submodule_search_locations=found.submodule_search_locations)
            if spec is None or spec.loader is None:
                return None
            module = importlib.util.module_from_spec(spec)
            sys.modules[private] = module
            sys.path.insert(0, where)
            try:
                if found.origin.endswith(".py"):
                    # From the source itself: a cached .pyc of an edited file of the same
                    # size within the same second would run the old code. (Without this
                    # file's own __future__ imports: dont_inherit.)
                    with open(found.origin, "rb") as fh:
                        code = compile(fh.read(), found.origin, "exec", dont_inherit=True)
                    exec(code, module.__dict__)
                else:
                    spec.loader.exec_module(module)
                # Checked again after it ran: another thread's load, its directory on
                # sys.path at the same time, may have given it that directory's module.
                problem = _sibling_conflict(where, top, found.origin) if found.origin.endswith(".py") else None
                if problem is not None:
                    raise ImportError(problem, name=top, path=found.origin)
            except BaseException:
                sys.modules.pop(private, None)
                sys.path.remove(where)
                raise
            sys.path.remove(where)
            _DIRECTORY_MODULES[(where, top)] = (module, _mtime(found.origin))
        return _submodule(module, where, top, rest)


def _submodule(module: Any, where: str, top: str, rest: str) -> Any:
    """``module`` (a directory's, under its private name) or its submodule ``rest``,
    imported with the directory on sys.path while it loads, as its package had; a
    missing one is named as written, not by the private name."""
    if not rest:
        return module
    sys.path.insert(0, where)
    try:
        return importlib.import_module(f"{module.__name__}.{rest}")
    except ModuleNotFoundError as exc:
        if exc.name is None or not exc.name.startswith(module.__name__):
            raise
        real = top + exc.name[len(module.__name__) :]
        raise ModuleNotFoundError(f"No module named {real!r} (in {where})", name=real) from None
    finally:
        sys.path.remove(where)


def load_callable(target: str, directory: str | None = None) -> Any:
    """The object ``"module:attribute"`` names (dots in the attribute walk into it). The
    module is looked for in ``directory`` first (a scenario's: ``Scenario.directory``;
    the module beside a scenario is the one it means, whatever else is on ``sys.path``:
    the same file however coopctl is launched), then on ``sys.path``, then in the
    current directory; each directory's copy of the module named is its own (under a
    private name), so two scenarios with a same-named module beside each run each their
    own, and it is loaded again when its file changes. The modules it imports are
    Python's, one per name: one beside it that the process already has from another
    file is refused (``ImportError`` naming both) rather than run in its place. A
    ``target`` that is not such a string raises ``TypeError`` (not a str) or
    ``ValueError``."""
    try:
        _rule_target(target)
    except _Invalid as exc:
        msg = f"load_callable: target: {exc.reason}"
        raise (TypeError(msg) if exc.type_error else ValueError(msg)) from None
    module_name, _, attr = target.partition(":")
    top = module_name.split(".")[0]
    module = _import_from_directory(directory, module_name) if directory else None
    if module is None:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != top:
                raise
            module = _import_from_directory(os.getcwd(), module_name)
            if module is None:
                places = [*([directory] if directory else []), "sys.path", os.getcwd()]
                raise ModuleNotFoundError(
                    f"No module named {top!r} (looked in {', '.join(p if p == 'sys.path' else repr(os.path.abspath(p)) for p in places)})",
                    name=top,
                ) from None
    obj: Any = module
    walked = module_name
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            where = getattr(module, "__file__", None)
            raise AttributeError(f"{walked} has no attribute {part!r}" + (f" (the module loaded from {where})" if where else "")) from None
        walked += f".{part}" if walked != module_name else f":{part}"
    return obj
