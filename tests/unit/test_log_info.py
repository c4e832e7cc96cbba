"""The reductions ``vfc log info`` and ``vfc log plot`` make of a log's series, on series with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from logs.info import rising_edges, spans, track_length
from logs.plot import heading_lines, pilot_pitch
from sim.rotation import rotation_matrix_from_euler


def test_spans_of_a_mode_series():
    """Runs of equal values, each ending where the next starts (the last at the last sample), named."""
    t = np.arange(8) * 0.5
    mode = np.array([0, 0, 2, 2, 2, 5, 5, 2], dtype=float)
    got = spans(t, mode, ("STABILIZE", "ALT_HOLD", "AUTO", "GUIDED", "LOITER", "RTL"))
    assert [(s.value, s.start, s.end) for s in got] == [("STABILIZE", 0.0, 1.0), ("AUTO", 1.0, 2.5),
                                                       ("RTL", 2.5, 3.5), ("AUTO", 3.5, 3.5)]
    assert sum(s.seconds for s in got) == pytest.approx(t[-1] - t[0])
    assert spans(np.zeros(0), np.zeros(0)) == ()
    assert [s.value for s in spans(t[:2], np.array([1.0, 1.0]))] == ["1"]


def test_rising_edges_count_a_flag_set_at_the_start():
    t = np.arange(6, dtype=float)
    assert list(rising_edges(t, np.array([0, 1, 1, 0, 1, 0]))) == [1.0, 4.0]
    assert list(rising_edges(t, np.array([1, 0, 0, 0, 0, 1]))) == [0.0, 5.0]
    assert list(rising_edges(t, np.zeros(6))) == []


def test_track_length_of_a_circle():
    """A circle of radius 10 m in 1000 steps of theta: 2 pi r, short by the chords' error (2 pi r theta^2 / 24
    = 1.0e-4 m in all; tolerance 2e-4 m)."""
    a = np.linspace(0, 2 * math.pi, 1001)
    assert track_length(10 * np.cos(a), 10 * np.sin(a), np.full_like(a, 5.0)) == pytest.approx(20 * math.pi,
                                                                                              abs=2e-4)
    assert track_length(np.zeros(1), np.zeros(1), np.zeros(1)) == 0.0


def test_heading_is_the_compass_heading_unwrapped_and_its_target_the_wrapped_error():
    """ENU yaw 0 (east) reads 90, pi/2 (north) 0, -pi/2 (south) 180; a yaw wobbling about +-pi (west) draws
    about 270 with no jump; two and a half turns counter-clockwise (ENU) draw as one line falling 900 degrees
    (compass headings turn the other way); the target line sits at heading + the wrapped error (1e-9 deg)."""
    h, _ = heading_lines(np.array([0.0, math.pi / 2, -math.pi / 2]), np.zeros(3))
    assert h[0] == pytest.approx(90.0) and h[1] == pytest.approx(0.0) and h[2] % 360 == pytest.approx(180.0)
    yaw = np.where(np.arange(200) % 2 == 0, math.pi - 0.01, -math.pi + 0.01)
    h, ref = heading_lines(yaw, np.full(200, math.pi))
    assert np.all(np.abs(h - 270.0) < 1.0), "one line about west"
    error = (90.0 - 180.0) - (90.0 - np.degrees(yaw))   # target heading (west) minus heading, then wrapped
    np.testing.assert_allclose(ref - h, (error + 180.0) % 360.0 - 180.0, atol=1e-9)
    spin = np.linspace(0, 5 * math.pi, 500)
    wrapped = (spin + math.pi) % (2 * math.pi) - math.pi
    h, _ = heading_lines(wrapped, wrapped)
    assert np.all(np.abs(np.diff(h)) < 2.0) and h[0] - h[-1] == pytest.approx(900.0)
    assert 0.0 <= h[0] < 360.0


def test_pitch_reads_nose_up_positive():
    """A positive FLU pitch (about the body's left axis) puts the nose down: the pilot's pitch is its
    negative. Checked with the simulator's own rotation: at logged pitch +0.2 rad the body x axis (the nose)
    points below the horizon, and the pilot's pitch is -0.2 rad."""
    r = rotation_matrix_from_euler(0.0, 0.2, 0.0)   # body -> world
    nose_z = r[2][0]                                 # world z of body x
    assert nose_z < -0.19
    assert pilot_pitch(np.array([0.2]))[0] == pytest.approx(-0.2)
