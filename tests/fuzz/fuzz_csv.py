"""atheris harness: the CSV log reader (gimbalkit.logs.csv_log through read_recording)."""

import atheris

with atheris.instrument_imports():
    from fuzz_target import file_target, main

    from gimbalkit.logs.recording import read_recording

if __name__ == "__main__":
    main(file_target(".csv", read_recording))
