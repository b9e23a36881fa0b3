"""The include graph of a scenario's model directives, checked before Drake reads it.

Drake's ``ProcessModelDirectives`` follows ``add_directives`` includes recursively and has no
guard against a file that includes itself (directly or through others): it recurses until the
process dies with a segmentation fault. :func:`check_directive_includes` walks the includes first
and refuses a cycle, an include that cannot be resolved or read, and graphs too deep or too large
to be a station, naming the chain of files.
"""

from __future__ import annotations

from pathlib import Path

from pydrake.multibody.parsing import LoadModelDirectives, ModelDirective, PackageMap

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.models import MODELS_PACKAGE_NAME, MODELS_PACKAGE_XML

#: Deepest chain of ``add_directives`` includes accepted (the station uses one level).
MAX_INCLUDE_DEPTH = 16
#: Most directive files read for one scenario.
MAX_INCLUDED_FILES = 256
#: Largest directives file read [bytes].
MAX_DIRECTIVES_BYTES = 1 << 20


def _package_map() -> PackageMap:
    package_map = PackageMap()
    if not package_map.Contains(MODELS_PACKAGE_NAME):
        package_map.AddPackageXml(str(MODELS_PACKAGE_XML))
    return package_map


def _resolve(url: str, package_map: PackageMap, where: str, chain: list[str]) -> Path:
    label = f"{where}: directives add_directives {url!r}" + (
        f" (included from {' -> '.join(chain)})" if chain else ""
    )
    try:
        resolved = package_map.ResolveUrl(url)
    except (RuntimeError, ValueError) as err:
        reason = str(err).strip().splitlines()[0] if str(err).strip() else "unresolvable"
        raise InputError(
            label, f"a package:// or file:// URL of a directives file ({reason})"
        ) from None
    path = Path(resolved)
    if not path.is_file():
        raise InputError(label, "an existing directives file")
    if path.stat().st_size > MAX_DIRECTIVES_BYTES:
        raise InputError(label, f"a directives file of at most {MAX_DIRECTIVES_BYTES} bytes")
    return path.resolve()


def check_directive_includes(directives: list[ModelDirective], where: str) -> None:
    """Refuse an ``add_directives`` include graph that Drake cannot process safely.

    Raises:
        InputError: a file includes itself (the message gives the cycle), an include is not a
            readable directives file, or the graph is deeper than :data:`MAX_INCLUDE_DEPTH` or
            reads more than :data:`MAX_INCLUDED_FILES` files.
    """
    package_map = _package_map()
    read = [0]

    def visit(items: list[ModelDirective], chain: list[Path]) -> None:
        for item in items:
            include = item.add_directives
            if include is None:
                continue
            names = [p.name for p in chain]
            path = _resolve(include.file, package_map, where, names)
            if path in chain:
                cycle = " -> ".join([*names[chain.index(path) :], path.name])
                raise InputError(
                    f"{where}: directives", f"includes that do not include themselves ({cycle})"
                )
            if len(chain) >= MAX_INCLUDE_DEPTH:
                raise InputError(
                    f"{where}: directives",
                    f"add_directives nested at most {MAX_INCLUDE_DEPTH} deep",
                )
            read[0] += 1
            if read[0] > MAX_INCLUDED_FILES:
                raise InputError(
                    f"{where}: directives", f"at most {MAX_INCLUDED_FILES} included files"
                )
            try:
                loaded = LoadModelDirectives(str(path))
            except (RuntimeError, ValueError, TypeError) as err:
                first = str(err).strip().splitlines()[0] if str(err).strip() else "unreadable"
                raise InputError(
                    f"{where}: directives {path.name}", f"a valid directives file ({first})"
                ) from None
            visit(loaded.directives, [*chain, path])

    visit(directives, [])
