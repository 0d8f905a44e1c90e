"""atheris harness: the MAT-file reader behind BROAD replays (gimbalkit.logs.broad)."""

import atheris

with atheris.instrument_imports():
    from fuzz_target import file_target, main

    from gimbalkit.logs.broad import read_broad

if __name__ == "__main__":
    main(file_target(".mat", read_broad))
