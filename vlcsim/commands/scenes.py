"""``vlcsim scenes``: list the bundled scenes and their LEDs."""

from __future__ import annotations

from vlcsim.commands import add_command


def register(sub) -> None:
    p = add_command(
        sub, "scenes", summary="list bundled scenes (name, path, LED ids and frequencies)",
        description="List the scenes that ship with vlcsim: name, file and each LED's id, "
        "waveform and frequency. Commands that take a scene accept these names or a path to "
        "a scene .xml file.",
        examples=["vlcsim scenes --json > scenes.json"])
    p.add_argument("--json", action="store_true", help="print one JSON list")
    p.set_defaults(func=run)


def scene_table() -> list[dict]:
    """One dict per bundled scene: name, path, LEDs (id, waveform kind, frequency_hz)."""
    from vlcsim.scene import bundled_scenes, parse_leds

    return [{"name": name, "path": str(path),
             "leds": [{"id": led.led_id, "waveform": led.waveform.kind,
                       "frequency_hz": getattr(led.waveform, "frequency_hz", None)}
                      for led in parse_leds(path)]}
            for name, path in bundled_scenes().items()]


def run(args) -> int:
    from vlcsim.io import print_json

    table = scene_table()
    if args.json:
        print_json(table)
        return 0
    for s in table:
        leds = ", ".join(f"{d['id']} ({d['waveform']}"
                         + (f" {d['frequency_hz']:g} Hz)" if d["frequency_hz"] else ")")
                         for d in s["leds"])
        print(f"{s['name']:12s} {leds}\n{'':12s} {s['path']}")
    return 0
