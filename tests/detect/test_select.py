"""strongest_per_id: one detection per LED id, the strongest by SNR (or by any key)."""

from types import SimpleNamespace

from vlcsim.detect.select import strongest_per_id


def _det(led_id, snr_db, tag, p_value=None):
    return SimpleNamespace(led_id=led_id, snr_db=snr_db, tag=tag, p_value=p_value)


def test_keeps_the_highest_snr_of_each_id_in_first_seen_order():
    dets = [_det(2, 10.0, "a"), _det(1, 5.0, "b"), _det(2, 12.0, "c"), _det(1, 5.0, "d"),
            _det(3, -1.0, "e")]
    best = strongest_per_id(dets)
    assert list(best) == [2, 1, 3]
    assert [d.tag for d in best.values()] == ["c", "b", "e"]  # a tie keeps the first


def test_key_and_empty_input():
    dets = [_det(1, 20.0, "a", p_value=1e-3), _det(1, 10.0, "b", p_value=1e-9)]
    assert strongest_per_id(dets, key=lambda d: -d.p_value)[1].tag == "b"
    assert strongest_per_id(iter([])) == {}
