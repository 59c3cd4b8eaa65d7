"""PSM's policy codebook as pure functions: binary codes, a key per state, the proto policies' actions.

A proto policy is named by a code c in {0, 1}^bits (PSM's ``z_bin``, 2^16 policies by default). Its
action at a state s is a fixed pseudo-random action read at the seed

    seed(c, s) = (int(c) + key(s)) mod (2^bits + 20000)

as in the released code's ``SamplingSeedActor``. The release materialises its table by seeding a
generator once per entry; here entry ``seed`` is computed on demand by an integer hash of
(seed, action dimension), so nothing is stored, nothing draws from a random generator, and every
device gives the same actions. Every function below is pure: its output depends on its arguments
only. Integers are int64 tensors kept below 2^63 at every step (no overflow on any backend).
"""

from __future__ import annotations

import torch

MASK32 = 0xFFFFFFFF
PRIME31 = 2**31 - 1  # modulus of the polynomial hash over an observation's 32-bit words
POLY_BASE = 1_000_003
MIX_MULTIPLIER = 0x45D9F3B
ACTION_SALT = 0x5BD1E995  # separates the action hash from the state hash
TABLE_HEADROOM = 20_000  # the release's table has 2^bits + 20000 entries


def mix32(x: torch.Tensor) -> torch.Tensor:
    """A 32-bit avalanche (two xor-shift-multiply rounds and a final xor-shift) of int64 values in [0, 2^32)."""
    x = (((x >> 16) ^ x) * MIX_MULTIPLIER) & MASK32
    x = (((x >> 16) ^ x) * MIX_MULTIPLIER) & MASK32
    return (x >> 16) ^ x


def state_key(obs: torch.Tensor) -> torch.Tensor:
    """key(s): (b,) int64 in [0, 2^32), a hash of each row's float32 bit pattern (0.0 and -0.0 agree).

    Row-wise: a state's key does not depend on the other rows of the batch, nor on the device.
    """
    words = (obs.float() + 0.0).contiguous().view(torch.int32).long() & MASK32  # + 0.0 turns -0.0 into 0.0
    h = torch.zeros(obs.shape[0], dtype=torch.long, device=obs.device)
    for column in range(words.shape[1]):
        h = (h * POLY_BASE + words[:, column]) % PRIME31
    return mix32(h)


def table_size(bits: int) -> int:
    return 2**bits + TABLE_HEADROOM


def sample_codes(n: int, bits: int, generator: torch.Generator, device: torch.device | str) -> torch.Tensor:
    """(n,) int64 codes drawn uniformly from [0, 2^bits): one proto policy per batch row."""
    return torch.randint(0, 2**bits, (n,), generator=generator, device=device)


def code_bits(codes: torch.Tensor, bits: int) -> torch.Tensor:
    """(n, bits) float z_bin in {0, 1}, least significant bit first: the codebook head's input."""
    return ((codes[:, None] >> torch.arange(bits, device=codes.device)) & 1).float()


def proto_seeds(codes: torch.Tensor, keys: torch.Tensor, bits: int) -> torch.Tensor:
    """seed(c, s) = (c + key(s)) mod (2^bits + 20000), the release's arithmetic."""
    return (codes + keys) % table_size(bits)


def proto_uniforms(seeds: torch.Tensor, width: int) -> torch.Tensor:
    """(n, width) floats in [0, 1): entry ``seed`` of the virtual table, one hash per component."""
    component = torch.arange(width, device=seeds.device)
    words = mix32(((seeds[:, None] * width + component) & MASK32) ^ ACTION_SALT)
    return (words.double() / 2.0**32).float()


PROTO_ACTION_RANGES = {"uniform": (-1.0, 1.0), "release": (-2.0, 0.0)}


def proto_actions(seeds: torch.Tensor, action_dim: int, kind: str = "uniform") -> torch.Tensor:
    """(n, action_dim) continuous proto actions, uniform on [-1, 1) or, ``kind="release"``, on [-2, 0).

    The release computes (u - 1) * 2 for u uniform on [0, 1), an operator-precedence slip for
    u * 2 - 1: its proto actions lie in [-2, 0), half of them outside the action box. ``uniform``
    is the intended [-1, 1); ``release`` reproduces the slip.
    """
    low, high = PROTO_ACTION_RANGES[kind]
    return low + (high - low) * proto_uniforms(seeds, action_dim)


def proto_action_indices(seeds: torch.Tensor, n_actions: int) -> torch.Tensor:
    """(n,) int64 discrete proto actions, uniform over the ``n_actions`` actions (tabular domains)."""
    return (proto_uniforms(seeds, 1)[:, 0] * n_actions).long().clamp(max=n_actions - 1)
