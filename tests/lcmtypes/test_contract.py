"""The wire contract: every ffm message is fixed-size (no LCM strings or variable arrays).
Regression test for a fuzzing finding: lcm 1.3.1's C string decoder (__string_decode_array) leaks the
buffer when the input ends early and trusts the wire length without a NUL check, so a C decoder of an
untrusted string field can leak or read past the end. runtime_event_t.text was a string; it is now int8[96]."""
import re
from pathlib import Path

LCM = Path(__file__).resolve().parents[2] / "lcmtypes"


def fields(text):
    body = text[text.index("{") + 1:text.rindex("}")]
    body = re.sub(r"//[^\n]*", "", body)
    return [f.split() for f in body.split(";") if f.strip() and not f.strip().startswith("const")]


def test_no_message_has_a_string_or_variable_length_array():
    files = sorted(LCM.glob("*.lcm"))
    assert len(files) == 5
    for f in files:
        for typ, name, *rest in fields(f.read_text()):
            assert typ != "string", f"{f.name}: field {name} is an LCM string"
            for dim in re.findall(r"\[([^\]]*)\]", name):
                assert dim.isdigit(), f"{f.name}: field {name} has a variable length"
