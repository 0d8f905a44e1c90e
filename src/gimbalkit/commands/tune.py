"""``gimbalkit tune``: measure a servo's step and frequency response, propose its tuning.

On the simulated servo of the named part (:mod:`gimbalsim.servo_response`: the part's
physics with a camera payload, commanded at the loop rate through the bus delay or the
pulse frame, as the loop would), it

1. on Dynamixel X parts, tries a grid of Position P / D gains and keeps the one with the
   widest −3 dB bandwidth whose 5° step overshoots at most 5 % (a camera should not
   swing past its target) and whose response peaks at most +1 dB (no resonance the
   base's vibration could excite);
2. measures the steady lag behind a 30 °/s ramp: less the loop's hold (half a period)
   and the bus delay or mean pulse-frame wait, the rate feed-forward **lead**;
3. measures the phase at 4 Hz: the lag beyond the lead (the servo's second-order part)
   plus the host's delays (IMU sample age, compute, hold, bus or frame) is the
   **latency** to predict over;

and prints the table and a ``[servos.tuning]`` block for ``rig.toml``.
"""

from __future__ import annotations

import math

#: Position P and D gain candidates (raw control-table units).
P_GRID = (640, 1000, 1600, 2400)
D_GRID = (0, 1600, 3200)
#: Host-side delay before the servo sees a goal, s: the IMU sample's mean age at 500 Hz
#: (1 ms) and the filter + controller compute (~1 ms, the demo's median 0.7 ms).
HOST_DELAY = 0.002


def register(sub) -> None:
    """Add the ``tune`` subcommand."""
    p = sub.add_parser(
        "tune",
        help="measure a servo's step and frequency response (simulated) and propose its tuning",
        description="Measure the step response, frequency response and ramp lag of the "
        "simulated servo of a part (with a camera payload, commanded at the loop rate) and "
        "propose position gains, the rate feed-forward lead and the latency to compensate.",
    )
    p.add_argument(
        "--part",
        default="xl430",
        help="servo part: xl430 (default), xm430, ax12, sg90, mg996r, digital-hs",
    )
    p.add_argument("--rate", type=float, default=200.0, metavar="HZ", help="loop rate (default 200)")
    p.add_argument(
        "--payload",
        default="0.12,0.015",
        metavar="KG,M",
        help="camera mass and centre-of-mass offset from the axis (default 0.12,0.015)",
    )
    p.set_defaults(func=run)


def _payload(text: str):
    from gimbalkit.commands.failure import UsageError
    from gimbalsim.actuators import Payload

    try:
        mass, offset = (float(x) for x in text.split(","))
        return Payload(mass, offset)
    except ValueError as exc:
        raise UsageError(
            f"--payload {text!r}: expected KG,M with mass >= 0 and offset >= 0 ({exc})"
        ) from None


def tune(part: str, rate: float = 200.0, payload=None, out=print) -> dict:
    """Measure and propose; returns ``{"gains", "lead_s", "latency_s", "candidates"}``.

    Parameters
    ----------
    part : str
    rate : float
        Loop rate, Hz.
    payload : gimbalsim.actuators.Payload, optional
    out : callable(str)
        Where the table goes.
    """
    from gimbalsim import servo_response as sr
    from gimbalsim.actuators import DYNAMIXEL_PARTS, HOBBY_PARTS
    from gimbalsim.stabilization import BUS_DELAY

    hobby = part in HOBBY_PARTS
    amp = math.radians(5.0 if hobby else 1.0)  # a hobby servo's dead band swallows 1°
    freqs = (2.0, 4.0, 8.0, 16.0)
    candidates = []
    grid = (
        [{}]
        if part not in DYNAMIXEL_PARTS or DYNAMIXEL_PARTS[part].protocol != 2.0
        else [{"position_p_gain": p, "position_d_gain": d} for p in P_GRID for d in D_GRID]
    )
    head = ("P", "D", "rise ms", "overshoot", "settle ms", "peak dB", "bw Hz")
    out(" ".join(f"{h:>{w}s}" for h, w in zip(head, (5, 5, 8, 9, 9, 7, 6))))
    for g in grid:
        st = sr.step_response(part, g or None, rate=rate)
        fr = sr.frequency_response(part, freqs, g or None, amplitude=amp, rate=rate)
        peak = 20 * math.log10(max(x[1] for x in fr))
        bw = sr.bandwidth_hz(fr)
        candidates.append({"gains": g, "step": st, "peak_db": peak, "bandwidth_hz": bw, "response": fr})
        out(
            f"{g.get('position_p_gain', '-')!s:>5s} {g.get('position_d_gain', '-')!s:>5s} "
            f"{1000 * st.rise:8.1f} {100 * st.overshoot:8.1f}% {1000 * st.settling:9.1f} {peak:7.2f} "
            f"{'>16' if bw is None else f'{bw:.1f}':>6s}"
        )
    ok = [c for c in candidates if c["step"].overshoot <= 0.05 and c["peak_db"] <= 1.0] or candidates
    best = max(ok, key=lambda c: (c["bandwidth_hz"] or 99.0, -c["step"].settling))
    gains = best["gains"]
    lag = sr.ramp_lag(part, gains or None, rate=rate)
    hold = 0.5 / rate
    wait = 0.5 * HOBBY_PARTS[part].frame_s if hobby else BUS_DELAY
    lead = max(0.0, lag - hold - wait)
    f4 = next(x for x in best["response"] if x[0] == 4.0)
    delay_4hz = -f4[2] / (2 * math.pi * 4.0)
    extra = max(0.0, delay_4hz - lag)
    latency = HOST_DELAY + hold + wait + extra
    out(
        f"\nramp lag {1000 * lag:.1f} ms (hold {1000 * hold:.1f}, {'frame' if hobby else 'bus'} "
        f"{1000 * wait:.1f}); 4 Hz delay {1000 * delay_4hz:.1f} ms"
    )
    return {"gains": gains, "lead_s": lead, "latency_s": latency, "candidates": candidates}


def run(args) -> int:
    """Entry point of ``gimbalkit tune``."""
    from gimbalkit.commands.failure import UsageError
    from gimbalkit.control.compensation import PART_DEFAULTS

    if args.part not in PART_DEFAULTS:
        raise UsageError(f"--part {args.part!r}: known parts are {', '.join(PART_DEFAULTS)}")
    if not (math.isfinite(args.rate) and 1.0 <= args.rate <= 2000.0):
        raise UsageError(f"--rate {args.rate:g}: must be 1-2000 Hz")
    res = tune(args.part, args.rate, _payload(args.payload))
    names = {"position_p_gain": "p_gain", "position_d_gain": "d_gain"}
    print("\nproposed (paste into rig.toml):\n")
    print("[servos.tuning]")
    print(f'part = "{args.part}"')
    print(f"latency_ms = {1000 * res['latency_s']:.1f}")
    for axis in ("pan", "tilt"):
        print(f"\n[servos.tuning.{axis}]")
        print(f"lead_ms = {1000 * res['lead_s']:.1f}")
        for item, value in res["gains"].items():
            print(f"{names[item]} = {value}")
    return 0
