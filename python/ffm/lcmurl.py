"""The one Python check of an LCM URL before anything opens it: the same rules as lcmtypes/ffm_lcm_url.h
(the C check of ffm-flight and ffsim-node), parsed, never a substring test (tests/lcmtypes/test_lcm_url.py
holds the two equal on a table of URLs).

    check(url) -> "udpm" | "memq" | "file"        accepted
    check(url) raises BadURL(one line of why)       rejected

LCM must stay on this machine (SPEC section 9): udpm:// only as udpm://[A.B.C.D:PORT]?ttl=0, the group an
IPv4 multicast address (first octet 224-239) in plain decimal (no leading zeros), PORT decimal 1-65535,
and a query of exactly one parameter, ttl, equal to "0" (so ttl=05, ttl=00, ttl=0x, ttl=0&ttl=1, attl=0, a
missing ttl are refused). An empty network part is LCM's default group. memq:// and file:// never send a
datagram and are accepted; every other provider, an empty URL, spaces, control or non-ASCII characters and
URLs of 1024 characters or more are refused.
"""
from __future__ import annotations

MAX = 1024


class BadURL(ValueError):
    """The URL is refused; the message says why in one line."""


def _decimal(s: str, i: int, end: int, max_digits: int) -> tuple[int, int]:
    """A decimal of 1..max_digits digits without a leading zero (except "0") at s[i:end]: (value, next i),
    value -1 when there is none."""
    start, v = i, 0
    while i < end and "0" <= s[i] <= "9":
        if i - start + 1 > max_digits:
            return -1, i
        v = v * 10 + ord(s[i]) - 48
        i += 1
    n = i - start
    if n == 0 or (n > 1 and s[start] == "0"):
        return -1, i
    return v, i


def check(url: str) -> str:
    if not url:
        raise BadURL("empty LCM URL (LCM would take LCM_DEFAULT_URL from the environment)")
    if len(url) >= MAX:
        raise BadURL("LCM URL too long")
    if any(not 0x20 < ord(c) < 0x7F for c in url):
        raise BadURL("LCM URL holds a space, a control or a non-ASCII character")
    sep = url.find("://")
    if sep < 0:
        raise BadURL("LCM URL has no provider:// prefix")
    provider = url[:sep]
    if provider == "memq":
        return "memq"
    if provider == "file":
        if sep + 3 >= len(url):
            raise BadURL("file:// LCM URL names no file")
        return "file"
    if provider != "udpm":
        raise BadURL("LCM provider must be udpm://, memq:// or file:// (others may leave the host)")
    i = sep + 3
    q = url.find("?", i)
    net_end = len(url) if q < 0 else q
    if any(c in "#&=/" for c in url[i:net_end]):
        raise BadURL("udpm:// network part must be A.B.C.D:PORT")
    if net_end > i:
        for k in range(4):
            octet, i = _decimal(url, i, net_end, 3)
            if octet < 0 or octet > 255:
                raise BadURL("udpm:// address must be a decimal IPv4 A.B.C.D")
            if k == 0 and not 224 <= octet <= 239:
                raise BadURL("udpm:// address must be an IPv4 multicast group (224-239.x.x.x)")
            if k < 3:
                if i >= net_end or url[i] != ".":
                    raise BadURL("udpm:// address must be a decimal IPv4 A.B.C.D")
                i += 1
        if i >= net_end or url[i] != ":":
            raise BadURL("udpm:// address needs :PORT")
        port, i = _decimal(url, i + 1, net_end, 5)
        if port < 1 or port > 65535 or i != net_end:
            raise BadURL("udpm:// port must be decimal 1-65535")
    if net_end >= len(url):
        raise BadURL("udpm:// LCM URL must say ?ttl=0 (missing ttl)")
    query = url[net_end + 1:]
    if query != "ttl=0":
        if not query.startswith("ttl=") or "&" in query:
            raise BadURL("udpm:// query must be exactly one parameter, ttl=0")
        raise BadURL("udpm:// ttl must be exactly 0 (no datagram may leave this host)")
    return "udpm"


def accepted(url: str) -> bool:
    try:
        check(url)
        return True
    except BadURL:
        return False
