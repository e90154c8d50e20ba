"""Print the include folders of Eigen, Pinocchio, coal and Boost, ';'-separated, for CMake; with
--library, the path of libpinocchio_default.so instead; with --library libcoal.so, coal's.

They ship in cmeel wheels (cmeel-eigen, libpinocchio, libcoal, cmeel-boost), each under
<site-packages>/cmeel.prefix/include (and lib); the build environment may spread them over
several site-packages folders. Exit status 1 if one is missing.
"""

import sys
from pathlib import Path

WANTED = {"eigen3": "eigen3/Eigen/Core", "pinocchio": "pinocchio/config.hpp", "coal": "coal/config.hh",
          "boost": "boost/version.hpp"}


LIBRARY = "libpinocchio_default.so"


def library(name: str = LIBRARY) -> int:
    """Pinocchio's algorithms compiled for double (the kernel links them instead of
    instantiating their templates: PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION), or another library
    of the cmeel wheels (libcoal.so: the collision shapes' distances)."""
    for entry in sys.path:
        path = Path(entry or ".") / "cmeel.prefix" / "lib" / name
        if path.is_file():
            print(path)
            return 0
    print(f"missing {name}", file=sys.stderr)
    return 1


def main() -> int:
    if sys.argv[1:2] == ["--library"]:
        return library(*sys.argv[2:3])
    found: dict[str, Path] = {}
    for entry in sys.path:
        include = Path(entry or ".") / "cmeel.prefix" / "include"
        for name, probe in WANTED.items():
            if name not in found and (include / probe).is_file():
                found[name] = include / "eigen3" if name == "eigen3" else include
    missing = sorted(set(WANTED) - set(found))
    if missing:
        print(f"missing C++ headers: {missing}", file=sys.stderr)
        return 1
    print(";".join(dict.fromkeys(str(p) for p in found.values())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
