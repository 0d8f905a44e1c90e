"""Manual input for the control loop: the keyboard in a terminal, a gamepad through evdev.

- :mod:`.mapping`, :mod:`.deadman`, :mod:`.keys`, :mod:`.actions`: the pure part (axis
  normalisation, deadzone, expo, rate vectors, the dead-man state machine, key decoding
  and bindings), no I/O;
- :mod:`.keyboard`, :mod:`.gamepad`: the readers at the edges (a terminal in cbreak mode,
  an evdev event device), each in its own thread;
- :mod:`.pilot`: applies their commands to the loop's modes, in the loop's thread;
- :mod:`.session`: opens the input a run asks for (``--manual``).
"""
