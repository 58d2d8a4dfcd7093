"""A CasADi solver whose functions run as compiled C, built once per problem and cached on disk.

CasADi evaluates an expanded NLP's functions (the cost, the constraints, their Jacobian and the
Lagrangian's Hessian) on its virtual machine; for :class:`~ballbeam_gym.controllers.nmpc.NMPC`
that is three quarters of a solve. :func:`compiled_nlpsol` writes those functions out as C
(what ``Function.generate_dependencies`` writes), and other functions of the problem beside them
(the NMPC's estimator's Gamma and its model step), compiles them into one shared library and
builds the same solver on it (``nlpsol(name, plugin, "library.so")``). The generated code
performs the virtual machine's operations in its order, and the C compiler is called without ``-ffast-math`` (no
reassociation, no fused multiply-adds on a baseline x86-64 target), so the solver's iterates are
the same numbers: the NMPC's voltages were equal to the bit over a 4000-step episode on this
project's machine (``tests/test_nmpc_compiled.py`` compares them on every run).

Compiling takes time (gcc -O1: about 25 s for the default NMPC's 4.4 MB of C; a tiny problem well
under a second), so the library is kept in a cache directory, named by a SHA-256 of the C source,
the compiler command and the CasADi version: a problem compiled once loads in milliseconds in
every later process, and an edited problem never loads a stale library. The directory is
``$BALLBEAM_CACHE_DIR/casadi`` if that variable is set, else ``$XDG_CACHE_HOME/ballbeam-tsfadsc/casadi``
(``~/.cache/ballbeam-tsfadsc/casadi`` on Linux); where it cannot be written, the library goes to a
temporary directory for this process alone. Libraries are written under a temporary name and
renamed, so processes compiling the same problem at once do not see each other's half-written
files. To clear the cache, delete the directory. The compiler is ``$CC`` if set, else ``cc`` or
``gcc`` on the ``PATH``.

A shared library runs code when loaded: only libraries this module compiled, from sources it
wrote, are loaded, from a directory of the user's own.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["CC_FLAGS", "cache_directory", "compiled_nlpsol", "compiler"]

#: The flags every library is compiled with. -O1 runs as fast as -O3 here in a third of the
#: compile time (-O0 takes half of -O1's time and gives back half the speed-up).
CC_FLAGS = ("-O1", "-fPIC", "-shared")


def compiler() -> list[str]:
    """The C compiler's command: ``$CC`` split as a shell would, else ``cc`` or ``gcc``.

    Raises:
        RuntimeError: when there is none.
    """
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    for name in ("cc", "gcc"):
        path = shutil.which(name)
        if path:
            return [path]
    raise RuntimeError(
        "compiled code (jit=True) needs a C compiler: none of $CC, cc or gcc was found; install "
        "one (e.g. gcc) or leave jit=False (the same voltages, 2-4 times slower)"
    )


def cache_directory() -> Path:
    """Where compiled libraries are kept (see the module's docstring); not created here."""
    base = os.environ.get("BALLBEAM_CACHE_DIR")
    if base:
        return Path(base) / "casadi"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "ballbeam-tsfadsc" / "casadi"


@functools.cache
def _process_directory() -> Path:
    """A temporary directory for this process's libraries, removed when it exits."""
    path = Path(tempfile.mkdtemp(prefix="ballbeam-casadi-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def _writable(directory: Path) -> Path:
    """``directory``, created if need be, or this process's temporary one where it cannot be."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=directory, prefix=".probe-", delete=True)
        probe.close()
    except OSError:
        return _process_directory()
    return directory


def _library(ca: Any, functions: list[Any], name: str) -> Path:
    """The shared library of ``functions`` (and what they call) as C: from the cache, or compiled.

    Raises:
        RuntimeError: without a C compiler, or when it fails (with the end of its output).
    """
    cc = compiler()
    with tempfile.TemporaryDirectory(prefix="ballbeam-casadi-src-") as work:
        # what Function.generate_dependencies writes, but into `work`, not the working directory
        generator = ca.CodeGenerator(name, {"with_header": False})
        for function in functions:
            generator.add(function)
        source = Path(generator.generate(f"{work}{os.sep}"))
        digest = hashlib.sha256(source.read_bytes())
        digest.update(repr((cc, CC_FLAGS, ca.__version__)).encode())
        directory = _writable(cache_directory())
        library = directory / f"{name}-{digest.hexdigest()[:32]}.so"
        if not library.exists():
            partial = directory / f".{library.name}.{os.getpid()}.tmp"
            command = [*cc, *CC_FLAGS, str(source), "-o", str(partial), "-lm"]
            try:
                done = subprocess.run(command, capture_output=True, text=True, check=False)
                if done.returncode != 0:
                    tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
                    raise RuntimeError(
                        f"compiling {name}'s C code failed ({shlex.join(command)}, exit "
                        f"{done.returncode}): " + " / ".join(tail)
                    )
                os.replace(partial, library)
            finally:
                partial.unlink(missing_ok=True)
    return library


def compiled_nlpsol(
    ca: Any,
    solver: Any,
    name: str,
    plugin: str,
    options: dict[str, Any],
    functions: Sequence[Any] = (),
) -> tuple[Any, list[Any]]:
    """``solver`` rebuilt on compiled C (the same problem, plugin and options), and ``functions``.

    One library per problem: the solver's functions and ``functions`` beside them.

    Args:
        ca: the ``casadi`` module.
        solver: an ``nlpsol`` built on an expanded (SX) problem.
        name: the new solver's name.
        plugin: its plugin (``"fatrop"``, ``"ipopt"``, ``"sqpmethod"``).
        options: its options (``expand`` is dropped: the library is already the expanded code).
        functions: further CasADi functions (SX, named apart from the solver's ``nlp_*``).

    Returns:
        ``(solver, [functions])`` on the library (``ca.external`` functions of the same names,
        inputs and outputs), loaded from the cache or compiled into it first.

    Raises:
        RuntimeError: without a C compiler, or when it fails (with the end of its output).
    """
    own = [solver.oracle(), *(solver.get_function(f) for f in solver.get_function())]
    library = str(_library(ca, [*own, *functions], name))
    rest = {k: v for k, v in options.items() if k != "expand"}
    compiled = [ca.external(f.name(), library) for f in functions]
    return ca.nlpsol(name, plugin, library, rest), compiled
