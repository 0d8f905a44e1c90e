"""atheris harness: calibration files (gimbalkit.calibration.calfile.load)."""

import atheris

with atheris.instrument_imports():
    from fuzz_target import file_target, main

    from gimbalkit.calibration import load

if __name__ == "__main__":
    main(file_target(".toml", load))
