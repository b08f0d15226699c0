"""``pincode.core.checksums``: the one file hash is plain SHA-256 of the bytes, whatever the file's size."""

import hashlib

import numpy as np
import pytest

from pincode.core.checksums import sha256_file


@pytest.mark.parametrize("size", [0, 3, 1 << 20, (1 << 20) + 7, 3 * (1 << 20) + 1])
def test_the_hash_of_a_file_is_the_sha256_of_its_bytes(tmp_path, size):
    data = b"abc" if size == 3 else np.random.default_rng(size).bytes(size)
    path = tmp_path / "f.bin"
    path.write_bytes(data)
    assert sha256_file(path) == sha256_file(str(path)) == hashlib.sha256(data).hexdigest()
    if size == 3:  # FIPS 180-2, appendix B.1: SHA-256("abc")
        assert sha256_file(path) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
