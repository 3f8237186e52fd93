"""``vlcsim cameras [--json]``: the camera presets with their timing, optics and sensor numbers.

``--json`` prints, as stdout's only content (the table goes to stderr), a JSON list with one
object per preset: every :class:`~vlcsim.camera.CameraPreset` field (``name``, ``width``,
``height``, ``row_time_s`` …) plus derived numbers (frame period, row rate, field of view, gain
at base ISO, unity-gain ISO, white level).
"""

from __future__ import annotations

from vlcsim.commands import add_command


def register(sub) -> None:
    p = add_command(
        sub, "cameras", summary="list camera presets (intrinsics, timing, sensor)",
        description="List the camera presets: image size, row readout time, frame period, field "
        "of view, intrinsics and sensor numbers (gain, noise, white level). Any command's "
        "--camera takes one of these names or a camera file.",
        examples=["vlcsim cameras --json > cameras.json"])
    p.add_argument("--json", action="store_true",
                   help="print a JSON list of presets (the table goes to stderr)")
    p.set_defaults(func=run)


def describe(preset) -> dict:
    """A preset's fields plus derived numbers (JSON-ready)."""
    d = preset.to_dict()
    d.update(base_gain_dn_per_e=preset.gain_at_base_iso_dn_per_e,
             frame_period_s=preset.frame_period_s, row_rate_hz=1.0 / preset.row_time_s,
             fov_x_deg=preset.fov_x_deg, fov_y_deg=preset.fov_y_deg,
             white_level_dn=preset.white_level_dn, unity_gain_iso=preset.unity_gain_iso)
    return d


def run(args) -> int:
    import functools
    import sys

    from vlcsim.camera import PRESETS
    from vlcsim.io import print_json

    rows = [describe(p) for p in PRESETS.values()]
    head = (f"{'name':11s} {'size':>10s} {'τ_row µs':>9s} {'τ_frame ms':>10s} {'fx px':>7s} "
            f"{'FoV x°':>6s} {'f/#':>4s} {'pitch µm':>8s} {'FW e-':>6s} {'read e-':>7s} "
            f"{'bits':>4s} {'black':>5s} {'ISO₀':>5s} {'K₀ DN/e-':>8s} {'ISO(K=1)':>8s}")
    say = functools.partial(print, file=sys.stderr if args.json else sys.stdout)
    say(head)
    for d in rows:
        say(f"{d['name']:11s} {str(d['width']) + '×' + str(d['height']):>10s} "
            f"{d['row_time_s'] * 1e6:9.3f} {d['frame_period_s'] * 1e3:10.2f} "
            f"{d['fx_px']:7.0f} {d['fov_x_deg']:6.1f} {d['f_number']:4.1f} "
            f"{d['pixel_pitch_m'] * 1e6:8.2f} {d['full_well_e']:6.0f} {d['read_noise_e']:7.1f} "
            f"{d['bit_depth']:4d} {d['black_level_dn']:5.0f} {d['base_iso']:5.0f} "
            f"{d['base_gain_dn_per_e']:8.4f} {d['unity_gain_iso']:8.0f}")
    if args.json:
        print_json(rows)
    return 0
