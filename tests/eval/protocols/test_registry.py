"""The protocol registry and ``firesight eval --protocol``."""

from __future__ import annotations

import pytest

from firesight.cli import main
from firesight.errors import InputError
from firesight.eval.protocols import PROTOCOLS, Protocol, get_protocol, parser_for


def test_list_names_every_protocol_with_one_line(capsys: pytest.CaptureFixture) -> None:
    assert main(["eval", "--protocol", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == sorted(PROTOCOLS)
    assert all(len(ln.split(None, 1)) == 2 for ln in lines)  # a description on every line
    for name in ("ir-heldout-sites", "smoke-split", "motion-warp", "motion-pan"):
        assert name in PROTOCOLS


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
def test_every_protocol_loads_and_parses_help(name: str) -> None:
    proto = get_protocol(name)
    assert isinstance(proto, Protocol) and proto.name == name
    assert proto.description and "\n" not in proto.description
    with pytest.raises(SystemExit) as exc:
        parser_for(proto).parse_args(["--help"])
    assert exc.value.code == 0


def test_unknown_protocol_is_an_error(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(InputError, match="unknown protocol"):
        get_protocol("nope")
    assert main(["eval", "--protocol", "nope"]) == 2
    assert "unknown protocol 'nope'" in capsys.readouterr().err


def test_eval_without_dataset_or_protocol_is_an_error(capsys: pytest.CaptureFixture) -> None:
    assert main(["eval"]) == 2
    assert "needs a DATASET" in capsys.readouterr().err
    assert main(["eval", "--protocol"]) == 2
    assert "needs a protocol name" in capsys.readouterr().err
