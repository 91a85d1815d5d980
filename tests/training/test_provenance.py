"""Code records of evaluations: docstrings and comments aside, the same code is the same."""
from training import provenance


def test_a_docstring_or_comment_edit_keeps_the_digest_and_a_code_edit_changes_it():
    base = {"a.py": b'"""Doc."""\ndef f(x):\n    """Doc."""\n    return x + 1  # one\n',
            "model.urdf": b"<robot/>"}
    docs = {**base, "a.py": b'"""Other doc."""\n# a comment\ndef f(x):\n    return x + 1\n'}
    code = {**base, "a.py": b'"""Doc."""\ndef f(x):\n    """Doc."""\n    return x + 2\n'}
    data = {**base, "model.urdf": b"<robot name='a1'/>"}
    digest = provenance._digest(base)
    assert provenance._digest(docs) == digest
    assert provenance._digest(code) != digest and provenance._digest(data) != digest


def test_records_compare_by_digest_and_unknown_is_none():
    now = provenance.code_version()
    assert set(now) == {"commit", "dirty", "paths", "digest"}
    assert provenance.same_code(now, dict(now)) in (True, None)  # None outside a git checkout
    assert provenance.same_code(now, {**now, "digest": "0" * 64}) is (
        None if now["digest"] is None else False)
    assert provenance.same_code(None, now) is None
    assert provenance.same_code({"commit": "x", "dirty": True}, now) is None
