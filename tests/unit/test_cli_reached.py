"""`vfc fly`'s line of items reached: distinct items of the mission, with the reports when DO_JUMP repeated
some (a count of reports alone said "10 item(s) reached of 7" for tests/data/missions/square.waypoints)."""

from vfc.app.cli import reached_text


def test_items_reached_counts_distinct_items_and_names_the_repeats():
    # a square flown twice by a DO_JUMP: items 2-5 reported on each pass
    reports = [1, 2, 3, 4, 5, 2, 3, 4, 5, 7]
    assert reached_text(reports, 7) == "6 of 7 items reached (10 reports: repeats by DO_JUMP)"
    assert reached_text([1, 2, 3], 5) == "3 of 5 items reached"
    assert reached_text([], 4) == "0 of 4 items reached"
