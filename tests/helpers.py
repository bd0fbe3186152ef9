import torch
from tensordict import TensorDict

from rcmac.envs import AUVHuntEnv


def eta_row(x, y, z, psi=0.0, u=0.0, w=0.0, r=0.0):
    return [x, y, z, psi, u, w, r]


def start_from(env: AUVHuntEnv, hunters, evader):
    """Reset every game of ``env`` to the given physical states.

    ``hunters``: [n_h][7] or [B][n_h][7]; ``evader``: [7] or [B][7].
    """
    B = env.num_envs
    h = torch.as_tensor(hunters, dtype=torch.float32)
    e = torch.as_tensor(evader, dtype=torch.float32)
    if h.dim() == 2:
        h = h.expand(B, *h.shape)
    if e.dim() == 1:
        e = e.expand(B, 7)
    td = TensorDict(
        {"hunters": TensorDict({"eta": h.clone()}, [B, env.n_hunters]),
         "evader": TensorDict({"eta": e.unsqueeze(1).clone()}, [B, 1])},
        batch_size=[B],
    )
    return env.reset(td, set_state=True)


def act(env: AUVHuntEnv, td, hunters=None, evader=None):
    """Step ``env`` with constant actions (zeros by default); returns the step output."""
    B, n = env.num_envs, env.n_hunters
    h = torch.zeros(B, n, 3) if hunters is None else torch.as_tensor(
        hunters, dtype=torch.float32).expand(B, n, 3)
    e = torch.zeros(B, 1, 3) if evader is None else torch.as_tensor(
        evader, dtype=torch.float32).expand(B, 1, 3)
    td = td.clone()
    td["hunters", "action"] = h.clone()
    td["evader", "action"] = e.clone()
    return env.step(td)["next"]


