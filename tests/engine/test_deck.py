"""Deck writing: values reach LIGGGHTS only as checked words and exact numbers."""

import pytest

from engine import deck as dk


@pytest.mark.parametrize("bad", ["a b", "x#y", "$v", "a&", "q'uote", 'd"q', "new\nline", ""])
def test_word_refuses_what_could_inject_commands(bad: str) -> None:
    with pytest.raises(ValueError):
        dk.word(bad)


def test_word_accepts_plain_file_names() -> None:
    assert dk.word("runs/case-1/particles.data") == "runs/case-1/particles.data"


@pytest.mark.parametrize("x", [0.1, 1e-5, 2.63e9, -3.25, 12, 1 / 3])
def test_num_round_trips(x: float) -> None:
    assert float(dk.num(x)) == x


def test_num_refuses_nan() -> None:
    with pytest.raises(ValueError):
        dk.num(float("nan"))


def test_deck_lines_cannot_hold_line_breaks() -> None:
    d = dk.Deck("t")
    with pytest.raises(ValueError):
        d.add("c", "run 1\nshell rm -rf /")


def test_deck_text_is_commented_and_ordered() -> None:
    d = dk.Deck("title")
    dk.header(d)
    dk.timestep(d, 1e-5)
    text = d.text()
    assert text.startswith("# title")
    assert text.index("atom_style granular") < text.index("timestep 1e-05")
    assert "communicate single vel yes" in text


def test_no_spec_string_can_start_a_new_deck_line() -> None:
    from engine import spec as sp

    with pytest.raises(sp.SpecError, match="preset"):
        sp.parse_spec({"preset": "x\nshell touch /tmp/p"})
    with pytest.raises(ValueError, match="one line"):
        dk.Deck("case\nshell touch /tmp/p")
