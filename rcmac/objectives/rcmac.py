"""RCMAC: the Regularized Competitor Model with maximum-entropy actor-critic (docs/algorithm.md#resolved).

Paper: "Multi-AUV Hunting Strategy Based on Regularized Competitor Model in Deep
Reinforcement Learning", Sec. 2.3-2.4, eq. (11)-(19), Algorithm 1; it extends ROMMEO-AC.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.objectives.common import LossModule

from rcmac.modules.distributions import (
    TanhNormalSample,
    normal_log_prob,
    safe_atanh,
    tanh_normal_log_prob,
    tanh_normal_log_prob_components,
    tanh_normal_log_prob_pre_tanh,
    tanh_normal_sample,
)
from rcmac.modules.networks import (
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    TwinQCritic,
)

__all__ = ["COMPETITOR_MODES", "RHO_ACTIONS", "RCMACLoss"]

RHO_ACTIONS = ("fresh", "buffer")
COMPETITOR_MODES = ("paper", "adversarial")
LOSS_FUNCTIONS = ("l2", "smooth_l1")
TARGET_OTHER_ACTIONS = ("rho", "buffer")
ACTOR_OTHER_ACTIONS = ("rho", "buffer")
_REDUCTIONS = ("mean", "sum")


def _next(key: NestedKey) -> tuple[str, ...]:
    return ("next", key) if isinstance(key, str) else ("next", *key)


def _per_agent(x: Tensor, like: Tensor) -> Tensor:
    """A root-level ``[*B, 1]`` entry as ``[*B, 1, 1]`` so it broadcasts over the agents."""
    return x.unsqueeze(-2) if x.ndim == like.ndim - 1 else x


@torch.no_grad()
def competitor_diagnostics(mean: Tensor, other: Tensor,
                           opponent_mask: Tensor | None) -> dict[str, Tensor]:
    """How well a model's mean ``a_-i`` (``mean``) matches the others' actual ``other``: the
    paper's Fig. 13. ``competitor_error``/``competitor_mse`` over all of ``a_-i``; where
    ``opponent_mask`` (``[n, other_dim]``, or None when there are no opponents) marks
    opponents, the same on their slice and the two means that Fig. 13 draws side by side
    (``competitor_opponent_mean``, ``opponent_action_mean``). No host synchronisation."""
    err = mean - other
    out = {"competitor_error": err.mean(), "competitor_mse": err.pow(2).mean()}
    if opponent_mask is not None:
        m = opponent_mask.expand_as(err)
        count = m.sum().clamp_min(1)

        def masked_mean(x: Tensor) -> Tensor:  # (where, not x * m: inf elsewhere stays out)
            return torch.where(m, x, torch.zeros_like(x)).sum() / count

        out["competitor_opponent_error"] = masked_mean(err)
        out["competitor_opponent_mse"] = masked_mean(err.pow(2))
        out["competitor_opponent_mean"] = masked_mean(mean)
        out["opponent_action_mean"] = masked_mean(other)
    return out


def _flip_grad(x: Tensor, mask: Tensor) -> Tensor:
    """``x`` unchanged in value, with the gradient sign flipped where ``mask`` is True."""
    return torch.where(mask, 2 * x.detach() - x, x)


class RCMACLoss(LossModule):
    r"""RCMAC's four losses for one group of agents (paper eq. 11-19, Algorithm 1).

    For agent :math:`i` with observation :math:`o_i`, global state :math:`s`, action
    :math:`a_i` and the others' joint action :math:`a_{-i}` (cooperators and opponents):
    critics :math:`Q_{w_k}(s, a_i, a_{-i})` (twins, Polyak targets :math:`\bar w_k`),
    conditional actor :math:`\pi_\theta(a_i|o_i,a_{-i})`, competitor model
    :math:`\rho_\phi(a_{-i}|o_i)` and prior :math:`P_\psi(a_{-i}|o_i)`, all tanh-Gaussian.
    With :math:`\hat a_{-i} = g_\phi(\epsilon; o_i) \sim \rho` and
    :math:`a_i = f_\theta(\epsilon'; o_i, \hat a_{-i}) \sim \pi`:

    .. math::

        J_Q &= \mathbb{E}_D\Big[\sum_k \tfrac12 \big(Q_{w_k}(s, a_i, a_{-i}) - y\big)^2\Big],
        \quad y = r + \gamma (1 - \text{terminated})\, \bar V(s')                 &(11)\\
        \bar V(s') &= \min_k Q_{\bar w_k}(s', a'_i, \hat a'_{-i})
            - \alpha \log\pi(a'_i|o'_i,\hat a'_{-i})
            - \beta\,[\log\rho(\hat a'_{-i}|o'_i) - \log P(\hat a'_{-i}|o'_i)]  &(12)\\
        J_\pi &= \mathbb{E}\big[\alpha \log\pi(a_i|o_i,\hat a_{-i})
            - \min_k Q_{w_k}(s, a_i, \hat a_{-i})\big]                               &(15)\\
        J_\rho &= \mathbb{E}\big[\beta\,(\log\rho(\hat a_{-i}|o_i) - \log P(\hat a_{-i}|o_i))
            - \min_k Q_{w_k}(s, a_i, \hat a_{-i})
            + \alpha\log\pi(a_i|o_i,\hat a_{-i})\big]                                 &(16)\\
        J_P &= -\mathbb{E}_D\big[\log P(a_{-i}|o_i)\big]                     &\text{(Alg. 1)}

    Resolved as docs/algorithm.md#resolved says: ``alpha`` weighs only pi's log-probability; the rho/P
    log-ratio has coefficient ``beta`` (1 in the paper); the target uses the current pi,
    rho and P (only the critics have target copies); the online critic term uses the
    buffer actions :math:`(a_i, a_{-i})`. In :math:`J_\rho`, :math:`a_i` is a fresh
    reparameterised sample :math:`f_\theta(\epsilon'; o_i, \hat a_{-i})` by default
    (``rho_action="fresh"``), or the buffer action (``"buffer"``; its log-prob is then taken
    with a clamped atanh). :math:`\log\rho - \log P` is evaluated on rho's pre-tanh sample,
    where the tanh Jacobians cancel exactly. Both critics' minimum is used wherever Q is
    evaluated at sampled actions (as in SAC).

    Gradient isolation: each term reaches only its own parameters. :math:`J_Q` steps the
    critics only (its target is computed without gradient); :math:`J_\pi` steps the actor
    only (:math:`\hat a_{-i}` is detached, Q is called with detached parameters);
    :math:`J_\rho` steps rho only (its gradient passes *through* Q, pi and P, called with
    detached parameters, eq. 19); :math:`J_P` steps the prior only; ``loss_alpha`` steps
    ``log_alpha`` only. The optimiser(s) stay outside the loss: one per network, or one
    over ``loss.parameters()`` fed ``sum`` of the losses, both work.

    ``competitor_mode="adversarial"`` (not in the paper): the opponents' slice of
    :math:`\hat a_{-i}` is fitted pessimistically. In :math:`J_\rho` the soft value
    :math:`Q(s, a_i, \hat a_{-i}) - \alpha\log\pi(a_i|o_i,\hat a_{-i})` is *minimised*
    with respect to the opponents' components of :math:`\hat a_{-i}` and maximised (as in
    the paper) with respect to the cooperators'; the :math:`\beta` KL to P and the
    reparameterised entropy term are unchanged. It is implemented by flipping the sign of
    the gradient that flows back into the opponents' slice of :math:`\hat a_{-i}` through
    Q and pi; the loss *value* is the same as in ``"paper"`` mode. ``opponent_mask`` says
    which components of :math:`a_{-i}` are opponents' (see
    :func:`rcmac.modules.opponent_mask`).

    Keys (defaults; with ``group="hunters"`` the per-agent ones become
    ``("hunters", name)``; next-step entries live under ``"next"`` as in TorchRL data):

    ============================  ===================================  ===========================
    key (``set_keys`` name)       shape                                meaning
    ============================  ===================================  ===========================
    ``observation``               ``[*B, n, obs_dim]``                 :math:`o_i`
    ``action``                    ``[*B, n, action_dim]``              :math:`a_i` (buffer)
    ``other_action``              ``[*B, n, (N-1)*action_dim]``        actual :math:`a_{-i}`
    ``predicted_other_action``    ``[*B, n, (N-1)*action_dim]``        :math:`\hat a_{-i}` acted
                                                                       on (optional, diagnostic)
    ``state``                     ``[*B, state_dim]``                  global :math:`s` (root)
    ``("next", reward)``          ``[*B, n, 1]`` (or ``[*B, 1]``)      :math:`r`
    ``("next", terminated)``      ``[*B, n, 1]`` (or ``[*B, 1]``)      no bootstrap if True
    ``("next", observation)``     ``[*B, n, obs_dim]``                 :math:`o'_i`
    ``("next", state)``           ``[*B, state_dim]``                  :math:`s'`
    ============================  ===================================  ===========================

    ``a_-i`` is laid out as in :mod:`rcmac.modules.joint` (all agents of all groups in group
    order, agent i left out); :func:`rcmac.modules.other_actions` builds it. The input
    tensordict is only read, never modified.

    Args:
        actor_network (ConditionalActor): :math:`\pi_\theta`.
        competitor_network (CompetitorModel): :math:`\rho_\phi`.
        prior_network (CompetitorPrior): :math:`P_\psi`.
        qvalue_network (TwinQCritic): the critic ensemble :math:`Q_{w_k}`.

    Keyword Args:
        group (str, optional): group name; sets the per-agent default keys to ``(group, name)``.
        gamma (float): discount factor. Default ``0.99``.
        beta (float): coefficient of :math:`\log\rho - \log P` in eq. 12 and 16. Default ``1.0``.
        alpha_init (float): initial entropy weight. Default ``1.0``.
        min_alpha, max_alpha (float, optional): clamp alpha when tuned.
        fixed_alpha (bool): keep alpha fixed (a buffer; :meth:`set_alpha` still changes it,
            e.g. for an annealing schedule). Default ``False`` (tuned as in SAC).
        target_entropy (float or "auto"): target of the tuned alpha; ``"auto"`` is
            ``-action_dim`` (per agent).
        alpha_per_component (bool): one entropy weight per action component, each tuned
            towards ``target_entropy / action_dim`` for its own component's entropy, in place
            of one weight for their sum (not in the paper; docs/algorithm.md#alpha-per-component).
            A saturated component's tanh Jacobian makes its entropy very negative, and with one
            weight for the sum the others then keep a wide spread; with one weight each, every
            component is held at its own share. ``alpha`` and ``set_alpha`` then hold one
            value per component. Default ``False``.
        rho_action ("fresh" | "buffer"): which :math:`a_i` enters :math:`J_\rho`.
        competitor_mode ("paper" | "adversarial"): see above.
        opponent_mask (bool tensor-like, optional): which components of :math:`a_{-i}` belong
            to opponents: shape ``[other_dim]``, ``[n, other_dim]``, or per other agent
            ``[N-1]`` / ``[n, N-1]``. Needed for ``"adversarial"`` and for the opponent-slice
            diagnostics.
        loss_function ("l2" | "smooth_l1"): critic regression loss; ``"l2"`` is
            :math:`\tfrac12 (Q-y)^2` (eq. 11).
        delay_qvalue (bool): keep Polyak target critics (update them with
            :class:`torchrl.objectives.SoftUpdate`). Default ``True``.
        prior_in_forward (bool): compute ``loss_prior`` in :meth:`forward` on the same batch.
            Set ``False`` to fit the prior on a separate window of recent transitions by
            calling :meth:`prior_loss` on that batch (docs/algorithm.md#resolved). Default ``True``.
        reduction ("mean" | "sum"): over batch and agents. Default ``"mean"``.
        target_other_action ("rho" | "buffer"): :math:`\hat a'_{-i}` of eq. 12 drawn from rho
            (the paper), or the others' actual next joint action ``("next", other_action)``
            (as MASAC's target; eq. 12 then has no :math:`\beta` term, nothing being drawn
            from rho). Default ``"rho"``.
        actor_other_action ("rho" | "buffer"): where :math:`J_\pi` (eq. 15) evaluates Q: at
            rho's draw :math:`\hat a_{-i}`, the one the actor is conditioned on (the paper), or
            at the others' actual :math:`a_{-i}` from the replay, the actor still conditioned on
            rho's (independent) draw. With ``"rho"`` the actor is scored as if the others
            played the very action it was told of, which the played opponent never does; with
            ``"buffer"`` it is scored against what the others actually did (as MASAC's actor).
            :math:`J_\rho` is unchanged. Default ``"rho"``.

    Returns (``forward``): a TensorDict with ``loss_qvalue``, ``loss_actor``,
    ``loss_competitor``, ``loss_prior`` (if ``prior_in_forward``), ``loss_alpha`` (if alpha
    is tuned), and the detached diagnostics ``alpha``, ``entropy`` (of pi),
    ``entropy_competitor`` (of rho), ``kl_competitor_prior`` (single-sample estimate),
    ``qvalue``, ``td_error``, ``competitor_error`` / ``competitor_mse`` (rho's mean action
    ``tanh(loc)``, the tanh-Gaussian's median, minus the actual :math:`a_{-i}`: signed mean
    and mean square; the paper's Fig. 13), ``competitor_opponent_error`` /
    ``competitor_opponent_mse`` (the same on the opponents' slice, when ``opponent_mask`` has
    opponents), ``competitor_opponent_mean`` / ``opponent_action_mean`` (rho's mean of the
    opponents' action beside their actual mean: Fig. 13's two curves), ``prior_mse``, and
    ``predicted_other_action_mse`` (when the batch holds ``predicted_other_action``).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.objectives import SoftUpdate
        >>> from rcmac.modules import (CompetitorModel, CompetitorPrior, ConditionalActor,
        ...                            TwinQCritic, opponent_mask)
        >>> from rcmac.objectives import RCMACLoss
        >>> sizes = {"hunters": 2, "evader": 1}
        >>> n, obs_dim, act, other, state_dim, B = 2, 10, 3, 6, 15, 8
        >>> kw = dict(share_params=True, num_cells=(32, 32))
        >>> loss = RCMACLoss(
        ...     ConditionalActor(obs_dim, act, other, n, **kw),
        ...     CompetitorModel(obs_dim, other, n, **kw),
        ...     CompetitorPrior(obs_dim, other, n, **kw),
        ...     TwinQCritic(state_dim, act, other, n, **kw),
        ...     group="hunters", gamma=0.97,
        ...     opponent_mask=opponent_mask(sizes, "hunters", act))
        >>> updater = SoftUpdate(loss, tau=0.005)
        >>> g = lambda *s: torch.rand(*s) * 2 - 1
        >>> td = TensorDict({
        ...     "hunters": {"observation": torch.randn(B, n, obs_dim), "action": g(B, n, act),
        ...                 "other_action": g(B, n, other)},
        ...     "state": torch.randn(B, state_dim),
        ...     "next": {"hunters": {"observation": torch.randn(B, n, obs_dim),
        ...                          "reward": torch.randn(B, n, 1),
        ...                          "terminated": torch.zeros(B, n, 1, dtype=torch.bool)},
        ...              "state": torch.randn(B, state_dim)},
        ... }, batch_size=[B])
        >>> out = loss(td)
        >>> sorted(k for k in out.keys() if k.startswith("loss_"))
        ['loss_actor', 'loss_alpha', 'loss_competitor', 'loss_prior', 'loss_qvalue']
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (``loss.set_keys(name=key)``).

        Attributes:
            observation (NestedKey): per-agent observation ``o_i``. Its ``("next", ...)``
                counterpart is read too. Defaults to ``"observation"``.
            action (NestedKey): per-agent buffer action ``a_i``. Defaults to ``"action"``.
            other_action (NestedKey): the others' actual joint action ``a_-i``. Defaults to
                ``"other_action"``.
            predicted_other_action (NestedKey): the ``â_-i`` the agent acted on (optional,
                diagnostics only). Defaults to ``"predicted_other_action"``.
            state (NestedKey): global state ``s`` (and ``("next", state)``). Defaults to
                ``"state"``.
            reward (NestedKey): read as ``("next", reward)``. Defaults to ``"reward"``.
            terminated (NestedKey): read as ``("next", terminated)``. Defaults to
                ``"terminated"``.
        """

        observation: NestedKey = "observation"
        action: NestedKey = "action"
        other_action: NestedKey = "other_action"
        predicted_other_action: NestedKey = "predicted_other_action"
        state: NestedKey = "state"
        reward: NestedKey = "reward"
        terminated: NestedKey = "terminated"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    _GROUP_KEYS = (
        "observation", "action", "other_action", "predicted_other_action", "reward", "terminated",
    )

    actor_network: ConditionalActor
    competitor_network: CompetitorModel
    prior_network: CompetitorPrior
    qvalue_network: TwinQCritic
    actor_network_params: TensorDictParams
    competitor_network_params: TensorDictParams
    prior_network_params: TensorDictParams
    qvalue_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_competitor_network_params: TensorDictParams
    target_prior_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: ConditionalActor,
        competitor_network: CompetitorModel,
        prior_network: CompetitorPrior,
        qvalue_network: TwinQCritic,
        *,
        group: str | None = None,
        gamma: float = 0.99,
        beta: float = 1.0,
        alpha_init: float = 1.0,
        min_alpha: float | None = None,
        max_alpha: float | None = None,
        fixed_alpha: bool = False,
        target_entropy: float | str = "auto",
        alpha_per_component: bool = False,
        rho_action: str = "fresh",
        competitor_mode: str = "paper",
        opponent_mask: Tensor | Sequence | None = None,
        loss_function: str = "l2",
        delay_qvalue: bool = True,
        prior_in_forward: bool = True,
        reduction: str = "mean",
        target_other_action: str = "rho",
        actor_other_action: str = "rho",
    ) -> None:
        super().__init__()
        for name, value, allowed in (
            ("rho_action", rho_action, RHO_ACTIONS),
            ("competitor_mode", competitor_mode, COMPETITOR_MODES),
            ("loss_function", loss_function, LOSS_FUNCTIONS),
            ("target_other_action", target_other_action, TARGET_OTHER_ACTIONS),
            ("actor_other_action", actor_other_action, ACTOR_OTHER_ACTIONS),
            ("reduction", reduction, _REDUCTIONS),
        ):
            if value not in allowed:
                raise ValueError(f"{name}={value!r}: must be one of {allowed}")
        self._check_networks(actor_network, competitor_network, prior_network, qvalue_network)
        self.n_agents = actor_network.n_agents
        self.action_dim = actor_network.action_dim
        self.other_action_dim = actor_network.other_action_dim
        self.group = group
        self.gamma = float(gamma)
        self.beta = float(beta)
        self.rho_action = rho_action
        self.competitor_mode = competitor_mode
        self.loss_function = loss_function
        self.target_other_action = target_other_action
        self.actor_other_action = actor_other_action
        self.reduction = reduction
        self.prior_in_forward = bool(prior_in_forward)
        self.delay_qvalue = bool(delay_qvalue)

        self.convert_to_functional(actor_network, "actor_network")
        self.convert_to_functional(competitor_network, "competitor_network")
        self.convert_to_functional(prior_network, "prior_network")
        self.convert_to_functional(
            qvalue_network, "qvalue_network", create_target_params=self.delay_qvalue
        )

        try:
            device = next(self.parameters()).device
        except StopIteration:  # pragma: no cover - networks always have parameters
            device = torch.device("cpu")
        if alpha_init <= 0:
            raise ValueError(f"alpha_init={alpha_init}: must be > 0")
        self.fixed_alpha = bool(fixed_alpha)
        self.alpha_per_component = bool(alpha_per_component)
        n_alpha = self.action_dim if self.alpha_per_component else None
        log_alpha = torch.full(() if n_alpha is None else (n_alpha,), math.log(alpha_init),
                               device=device)
        if self.fixed_alpha:
            self.register_buffer("log_alpha", log_alpha)
        else:
            self.register_parameter("log_alpha", torch.nn.Parameter(log_alpha))
        self.min_log_alpha = None if min_alpha is None else math.log(min_alpha)
        self.max_log_alpha = None if max_alpha is None else math.log(max_alpha)
        if target_entropy == "auto":
            target_entropy = -float(self.action_dim)
        target = float(target_entropy)
        # one component's share of the target when each component has its own alpha
        target_entropy = (torch.tensor(target, device=device) if n_alpha is None
                          else torch.full((n_alpha,), target / n_alpha, device=device))
        self.register_buffer("target_entropy", target_entropy)

        mask = self._make_opponent_mask(opponent_mask)
        if competitor_mode == "adversarial" and (mask is None or not bool(mask.any())):
            raise ValueError(
                "competitor_mode='adversarial' needs an opponent_mask with at least one "
                "opponent component (see rcmac.modules.opponent_mask)"
            )
        self.register_buffer("opponent_mask", None if mask is None else mask.to(device))
        # settled here, not at each update: are there opponent components to diagnose?
        self._has_opponents = mask is not None and bool(mask.any())

        if group is not None:
            self.set_keys(**{k: (group, k) for k in self._GROUP_KEYS})

    # ------------------------------------------------------------------ setup
    @staticmethod
    def _check_networks(actor, competitor, prior, qvalue) -> None:
        kinds = ((actor, ConditionalActor, "actor_network"),
                 (competitor, CompetitorModel, "competitor_network"),
                 (prior, CompetitorModel, "prior_network"),
                 (qvalue, TwinQCritic, "qvalue_network"))
        for net, cls, name in kinds:
            if not isinstance(net, cls):
                raise TypeError(f"{name} must be a {cls.__name__}, got {type(net).__name__}")
        n = {actor.n_agents, competitor.n_agents, prior.n_agents, qvalue.n_agents}
        if len(n) != 1:
            raise ValueError(f"the networks disagree on n_agents: {sorted(n)}")
        other = {actor.other_action_dim, competitor.other_action_dim, prior.other_action_dim,
                 qvalue.other_action_dim}
        if len(other) != 1:
            raise ValueError(f"the networks disagree on other_action_dim: {sorted(other)}")
        if actor.action_dim != qvalue.action_dim:
            raise ValueError(f"actor action_dim {actor.action_dim} != critic action_dim "
                             f"{qvalue.action_dim}")
        obs = {actor.observation_dim, competitor.observation_dim, prior.observation_dim}
        if len(obs) != 1:
            raise ValueError(f"the networks disagree on observation_dim: {sorted(obs)}")
        if qvalue.num_critics < 1:
            raise ValueError("qvalue_network needs at least one critic")

    def _make_opponent_mask(self, mask) -> Tensor | None:
        if mask is None:
            return None
        m = torch.as_tensor(mask).to(torch.bool)
        d, do, n = self.action_dim, self.other_action_dim, self.n_agents
        if m.ndim not in (1, 2) or (m.ndim == 2 and m.shape[0] not in (1, n)):
            raise ValueError(f"opponent_mask of shape {tuple(m.shape)}: expected [{do}], "
                             f"[{n}, {do}], [{do // d}] or [{n}, {do // d}]")
        if m.shape[-1] == do:
            pass
        elif m.shape[-1] * d == do:
            m = m.repeat_interleave(d, dim=-1)
        else:
            raise ValueError(f"opponent_mask has {m.shape[-1]} entries per agent; expected "
                             f"{do} (one per component of a_-i) or {do // d} (one per other agent)")
        return m.reshape(-1, do).expand(n, do).clone()

    def make_value_estimator(self, value_type=None, **hyperparams):
        raise NotImplementedError(
            "RCMACLoss computes its own one-step soft target (eq. 11-12): the value involves "
            "rho and P, so torchrl's value estimators do not apply; set gamma in the constructor"
        )

    def load_state_dict(self, state_dict: Mapping[str, Any], *args, **kwargs):
        out = super().load_state_dict(state_dict, *args, **kwargs)
        self._erase_cache()
        return out

    @property
    def in_keys(self) -> list[NestedKey]:
        k = self.tensor_keys
        return [k.observation, k.action, k.other_action, k.state, _next(k.reward),
                _next(k.terminated), _next(k.observation), _next(k.state)]

    @property
    def out_keys(self) -> list[str]:
        keys = ["loss_qvalue", "loss_actor", "loss_competitor"]
        if self.prior_in_forward:
            keys.append("loss_prior")
        if not self.fixed_alpha:
            keys.append("loss_alpha")
        keys += ["alpha", "entropy", "entropy_competitor", "kl_competitor_prior",
                 "qvalue", "td_error", "competitor_error", "competitor_mse", "prior_mse"]
        if self.alpha_per_component:
            keys += [f"{name}_{k}" for k in range(self.action_dim) for name in ("alpha", "entropy")]
        return keys

    # ----------------------------------------------------------------- alpha
    @property
    def _alpha(self) -> Tensor:
        if self.min_log_alpha is not None or self.max_log_alpha is not None:
            self.log_alpha.data.clamp_(self.min_log_alpha, self.max_log_alpha)
        with torch.no_grad():
            return self.log_alpha.exp()

    @property
    def alpha(self) -> Tensor:
        """The current entropy weight (detached; one per action component with
        ``alpha_per_component``)."""
        return self._alpha

    def _log_prob_parts(self, pi: TanhNormalSample) -> Tensor | None:
        """Each action component's ``log pi_k(a_ik|.)`` with ``alpha_per_component``, else None."""
        if not self.alpha_per_component:
            return None
        return tanh_normal_log_prob_components(pi.pre_tanh, pi.loc, pi.log_std)

    def _alpha_log_prob(self, alpha: Tensor, pi: TanhNormalSample,
                        parts: Tensor | None = None) -> Tensor:
        """``alpha log pi(a_i|.)`` of eqs. 12, 15 and 16, shape ``[..., 1]``: with one alpha
        per action component, ``sum_k alpha_k log pi_k(a_ik|.)`` over the diagonal
        tanh-Gaussian's factors (``parts``: :meth:`_log_prob_parts`, if already at hand)."""
        if not self.alpha_per_component:
            return alpha * pi.log_prob
        parts = self._log_prob_parts(pi) if parts is None else parts
        return (alpha * parts).sum(-1, keepdim=True)

    def set_alpha(self, value: float) -> None:
        """Set alpha in place (e.g. an annealing schedule for a fixed alpha)."""
        if value <= 0:
            raise ValueError(f"alpha={value}: must be > 0")
        self.log_alpha.data.fill_(math.log(value))

    # -------------------------------------------------------------- plumbing
    def _params(self, name: str, *, detach: bool = False, target: bool = False) -> dict:
        """Flat ``{param name: tensor}`` of a network (cached; refreshed on .to()/load)."""
        cache = self.__dict__.setdefault("_cache_rcmac_params", {})
        key = (name, detach, target)
        out = cache.get(key)
        if out is None:
            params = getattr(self, ("target_" if target else "") + name + "_params")
            flat = params.flatten_keys(".")
            out = {k: (v.detach() if detach else v) for k, v in flat.items()}
            cache[key] = out
        return out

    def _weights(self, name: str, *, detach: bool, target: bool):
        """The network's ``(weight, bias)`` per layer for :meth:`AgentMLP.forward`, or None
        when its parameters are not exactly those (a subclass with more: functional_call)."""
        cache = self.__dict__.setdefault("_cache_rcmac_weights", {})
        key = (name, detach, target)
        if key not in cache:
            flat = self._params(name, detach=detach, target=target)
            n = len(getattr(self, name).net.layers)
            keys = [(f"net.layers.{i}.weight", f"net.layers.{i}.bias") for i in range(n)]
            ok = set(flat) == {k for pair in keys for k in pair}
            cache[key] = [(flat[w], flat[b]) for w, b in keys] if ok else None
        return cache[key]

    def _run(self, name: str, *args: Tensor, detach: bool = False, target: bool = False):
        """Call a network with the loss's (optionally detached / target) parameters."""
        weights = self._weights(name, detach=detach, target=target)
        if weights is not None:  # no module reparametrisation: a third of the forward's time
            return getattr(self, name)(*args, weights=weights)
        return torch.func.functional_call(
            getattr(self, name), self._params(name, detach=detach, target=target), args
        )

    def _rho(self, observation: Tensor, noise: Tensor, *, detach: bool) -> TanhNormalSample:
        loc, log_std = self._run("competitor_network", observation, detach=detach)
        return tanh_normal_sample(loc, log_std, noise)  # â_-i = g_phi(eps; o_i)

    def _pi(self, observation: Tensor, other: Tensor, noise: Tensor, *,
            detach: bool) -> TanhNormalSample:
        loc, log_std = self._run("actor_network", observation, other, detach=detach)
        return tanh_normal_sample(loc, log_std, noise)  # a_i = f_theta(eps; o_i, â_-i)

    def _min_q(self, state: Tensor, action: Tensor, other: Tensor, *, detach: bool = False,
               target: bool = False) -> Tensor:
        q = self._run("qvalue_network", state, action, other, detach=detach, target=target)
        return q.min(0).values

    def _reduce(self, x: Tensor) -> Tensor:
        return x.mean() if self.reduction == "mean" else x.sum()

    def _draw_noise(self, batch_shape: torch.Size, device: torch.device,
                    dtype: torch.dtype) -> dict[str, Tensor]:
        """The standard-normal noise of one update (override or patch it to fix the noise).

        Keys: ``"competitor"``/``"actor"`` (at ``o``, shared by J_pi and J_rho) and
        ``"next_competitor"``/``"next_actor"`` (at ``o'``, for the target of J_Q).
        """
        n, da, do = self.n_agents, self.action_dim, self.other_action_dim

        def r(d):
            return torch.randn(*batch_shape, n, d, device=device, dtype=dtype)

        return {"competitor": r(do), "actor": r(da), "next_competitor": r(do), "next_actor": r(da)}

    def _read(self, td: TensorDictBase, *, need_next: bool = True) -> dict[str, Tensor]:
        k = self.tensor_keys
        data = {"observation": td.get(k.observation), "action": td.get(k.action),
                "other_action": td.get(k.other_action), "state": td.get(k.state),
                "predicted_other_action": td.get(k.predicted_other_action, None)}
        if need_next:
            data["next_observation"] = td.get(_next(k.observation))
            data["next_state"] = td.get(_next(k.state))
            data["reward"] = _per_agent(td.get(_next(k.reward)), data["observation"])
            data["terminated"] = _per_agent(td.get(_next(k.terminated)), data["observation"])
            if self.target_other_action == "buffer":
                data["next_other_action"] = td.get(_next(k.other_action))
        return data

    def _noise_for(self, data: Mapping[str, Tensor]) -> dict[str, Tensor]:
        obs = data["observation"]
        return self._draw_noise(obs.shape[:-2], obs.device, obs.dtype)

    # ---------------------------------------------------------------- losses
    def _log_ratio(self, observation: Tensor, rho: TanhNormalSample) -> tuple[Tensor, Tensor]:
        """``(log rho(â) - log P(â), P's loc)`` at rho's draw ``â``, the prior's parameters
        detached. Taken on the pre-tanh sample, where the tanh Jacobians cancel exactly."""
        loc_p, log_std_p = self._run("prior_network", observation, detach=True)
        log_ratio = (normal_log_prob(rho.pre_tanh, rho.loc, rho.log_std)
                     - normal_log_prob(rho.pre_tanh, loc_p, log_std_p))
        return log_ratio, loc_p

    def _soft_target(self, data, noise, alpha: Tensor, terminated: Tensor) -> Tensor:
        """``y = r + gamma (1 - terminated) Vbar(s')`` (eq. 11-12), without gradient."""
        next_obs, next_state = data["next_observation"], data["next_state"]
        if self.target_other_action == "buffer":  # the others' actual a'_-i, as MASAC's target
            other = data["next_other_action"]
            pi = self._pi(next_obs, other, noise["next_actor"], detach=True)
            q_next = self._min_q(next_state, pi.action, other, detach=True,
                                 target=self.delay_qvalue)
            # nothing drawn from rho: no log rho - log P
            v_next = q_next - self._alpha_log_prob(alpha, pi)
            bootstrap = torch.where(terminated, torch.zeros_like(v_next), v_next)
            return data["reward"] + self.gamma * bootstrap
        rho = self._rho(next_obs, noise["next_competitor"], detach=True)  # â'_-i ~ rho(.|o')
        log_ratio, _ = self._log_ratio(next_obs, rho)
        pi = self._pi(next_obs, rho.action, noise["next_actor"], detach=True)  # a'_i ~ pi
        q_next = self._min_q(next_state, pi.action, rho.action, detach=True,
                             target=self.delay_qvalue)  # min_k Q_target_k, eq. 12
        v_next = q_next - self._alpha_log_prob(alpha, pi) - self.beta * log_ratio  # eq. 12
        bootstrap = torch.where(terminated, torch.zeros_like(v_next), v_next)
        return data["reward"] + self.gamma * bootstrap  # y, eq. 11 / Algorithm 1

    def _qvalue_loss(self, data, noise) -> tuple[Tensor, dict[str, Tensor]]:
        alpha = self._alpha
        terminated = data["terminated"].to(torch.bool)
        with torch.no_grad():
            # nothing to bootstrap (one-step games): skip the target's four network passes
            if not torch.compiler.is_compiling() and bool(terminated.all()):
                target = data["reward"].to(data["observation"].dtype)
            else:
                target = self._soft_target(data, noise, alpha, terminated)
        q = self._run("qvalue_network", data["state"], data["action"], data["other_action"])
        target = target.expand_as(q[0])
        if self.loss_function == "l2":
            per_critic = 0.5 * (q - target).pow(2)  # eq. 11
        else:
            per_critic = torch.nn.functional.smooth_l1_loss(
                q, target.expand_as(q), reduction="none")
        loss = self._reduce(per_critic.sum(0))
        meta = {"qvalue": q.detach().mean(), "td_error": (q.detach() - target).abs().mean()}
        return loss, meta

    def _actor_loss(self, data, noise, a_hat: Tensor | None = None
                    ) -> tuple[Tensor, dict[str, Tensor]]:
        obs = data["observation"]
        if a_hat is None:
            with torch.no_grad():
                a_hat = self._rho(obs, noise["competitor"], detach=True).action  # â_-i ~ rho
        a_hat = a_hat.detach()  # J_pi does not move rho
        pi = self._pi(obs, a_hat, noise["actor"], detach=False)  # a_i = f_theta(eps; o_i, â_-i)
        # Q at â_-i (eq. 15), or at the others' actual a_-i (actor_other_action="buffer")
        scored = a_hat if self.actor_other_action == "rho" else data["other_action"]
        q = self._min_q(data["state"], pi.action, scored, detach=True)
        parts = self._log_prob_parts(pi)
        loss = self._reduce(self._alpha_log_prob(self._alpha, pi, parts) - q)  # eq. 15
        return loss, self._actor_meta(pi, parts)

    def _competitor_loss(self, data, noise, rho: TanhNormalSample | None = None
                         ) -> tuple[Tensor, dict[str, Tensor]]:
        obs = data["observation"]
        alpha = self._alpha
        if rho is None:
            rho = self._rho(obs, noise["competitor"], detach=False)  # â_-i = g_phi(eps; o_i)
        log_ratio, loc_p = self._log_ratio(obs, rho)  # eq. 16
        a_hat = rho.action
        if self.competitor_mode == "adversarial":
            # opponents' slice descends the soft value instead of ascending it
            a_hat = _flip_grad(a_hat, self.opponent_mask)
        if self.rho_action == "fresh":
            pi = self._pi(obs, a_hat, noise["actor"], detach=True)  # a_i = f_theta(eps'; o, â)
        else:
            a_i = data["action"]  # a_i from D (eq. 16 as printed)
            loc_a, log_std_a = self._run("actor_network", obs, a_hat, detach=True)
            u = safe_atanh(a_i)  # (clamped, see rcmac.modules.distributions)
            pi = TanhNormalSample(a_i, u, tanh_normal_log_prob_pre_tanh(u, loc_a, log_std_a),
                                  loc_a, log_std_a)
        q = self._min_q(data["state"], pi.action, a_hat, detach=True)
        loss = self._reduce(self.beta * log_ratio - q + self._alpha_log_prob(alpha, pi))  # eq. 16
        return loss, self._competitor_meta(rho, log_ratio, loc_p, data)

    def _prior_loss(self, data) -> Tensor:
        loc, log_std = self._run("prior_network", data["observation"])
        log_p = tanh_normal_log_prob(data["other_action"], loc, log_std)  # clamped atanh of a_-i
        return self._reduce(-log_p)  # J_P: maximum likelihood of the actual a_-i (Alg. 1)

    @staticmethod
    def _actor_meta(pi: TanhNormalSample, parts: Tensor | None) -> dict[str, Tensor]:
        meta = {"log_prob": pi.log_prob.detach()}
        if parts is not None:
            meta["log_prob_components"] = parts.detach()
        return meta

    def _alpha_loss(self, meta: Mapping[str, Tensor]) -> Tensor:
        if self.alpha_per_component:  # each component's alpha towards its share, as SAC
            parts = meta["log_prob_components"]
            return self._reduce((-self.log_alpha * (parts + self.target_entropy)).sum(-1))
        return self._reduce(-self.log_alpha * (meta["log_prob"] + self.target_entropy))  # as SAC

    # -------------------------------------------------- public, one at a time
    def qvalue_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """``J_Q`` (eq. 11-12) and its diagnostics."""
        data = self._read(tensordict)
        return self._qvalue_loss(data, self._noise_for(data))

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """``J_pi`` (eq. 15); metadata holds pi's (detached) log-probabilities."""
        data = self._read(tensordict, need_next=False)
        return self._actor_loss(data, self._noise_for(data))

    def competitor_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """``J_rho`` (eq. 16) and the competitor-model diagnostics."""
        data = self._read(tensordict, need_next=False)
        return self._competitor_loss(data, self._noise_for(data))

    def prior_loss(self, tensordict: TensorDictBase) -> Tensor:
        """``J_P``: reads only ``observation`` and ``other_action`` (any batch, e.g. a recent window)."""
        k = self.tensor_keys
        return self._prior_loss({"observation": tensordict.get(k.observation),
                                 "other_action": tensordict.get(k.other_action)})

    def _fused_actor_competitor_loss(self, data, noise, rho: TanhNormalSample):
        """``J_pi`` and ``J_rho`` from one pass of pi and Q (``rho_action="fresh"`` only).

        With the same noise, ``J_rho = beta (log rho - log P) + J_pi`` in value: both
        evaluate pi and Q at ``(o_i, â_-i)``. One pass with pi's parameters and ``â_-i``
        both live gives, in ``J_pi``'s graph, the actor's gradient (the log-ratio does not
        depend on theta) and rho's gradient through Q and pi (eq. 19). So ``loss_actor`` is
        returned with that graph and ``loss_competitor`` as ``beta * log_ratio`` plus the
        detached value of ``J_pi``: the *sum* of the terms has exactly the gradients of
        :meth:`forward`'s (one pi and two Q passes fewer), but each term alone no longer
        reaches only its own network.
        """
        obs = data["observation"]
        log_ratio, loc_p = self._log_ratio(obs, rho)  # eq. 16
        a_hat = rho.action
        if self.competitor_mode == "adversarial":
            a_hat = _flip_grad(a_hat, self.opponent_mask)  # only rho's gradient is flipped
        pi = self._pi(obs, a_hat, noise["actor"], detach=False)  # a_i = f_theta(eps'; o, â)
        q = self._min_q(data["state"], pi.action, a_hat, detach=True)
        parts = self._log_prob_parts(pi)
        soft = self._alpha_log_prob(self._alpha, pi, parts) - q
        loss_actor = self._reduce(soft)  # eq. 15; its graph also carries eq. 16's rho path
        loss_comp = self._reduce(self.beta * log_ratio) + loss_actor.detach()  # eq. 16
        meta = self._competitor_meta(rho, log_ratio, loc_p, data)
        return loss_actor, loss_comp, self._actor_meta(pi, parts), meta

    @torch.no_grad()
    def _competitor_meta(self, rho: TanhNormalSample, log_ratio: Tensor, loc_p: Tensor,
                         data) -> dict[str, Tensor]:
        other = data["other_action"]
        meta = {
            "entropy_competitor": -rho.log_prob.mean(),
            "kl_competitor_prior": log_ratio.mean(),
            # rho's mean vs the actual a_-i (Fig. 13)
            **competitor_diagnostics(torch.tanh(rho.loc), other,
                                     self.opponent_mask if self._has_opponents else None),
            "prior_mse": (torch.tanh(loc_p) - other).pow(2).mean(),
        }
        predicted = data.get("predicted_other_action")
        if predicted is not None:
            meta["predicted_other_action_mse"] = (predicted - other).pow(2).mean()
        return meta

    def forward(self, tensordict: TensorDictBase, *, fused: bool = False) -> TensorDictBase:
        """All of RCMAC's losses on one batch.

        ``fused=True`` (used by training; ``rho_action="fresh"`` only) computes ``J_pi`` and
        ``J_rho`` in one pass (:meth:`_fused_actor_competitor_loss`): the same values, and
        the same gradients for their *sum*; with the default ``fused=False`` every term
        reaches only its own network (e.g. to step networks with separate backwards).
        """
        data = self._read(tensordict)
        noise = self._noise_for(data)
        loss_q, meta_q = self._qvalue_loss(data, noise)
        # one draw â_-i = g_phi(eps; o_i) serves J_rho (with its graph) and J_pi (detached)
        rho = self._rho(data["observation"], noise["competitor"], detach=False)
        if fused and self.rho_action == "fresh" and self.actor_other_action == "rho":
            loss_actor, loss_comp, meta_actor, meta_comp = self._fused_actor_competitor_loss(
                data, noise, rho)
        else:
            loss_actor, meta_actor = self._actor_loss(data, noise, a_hat=rho.action)
            loss_comp, meta_comp = self._competitor_loss(data, noise, rho=rho)
        out: dict[str, Tensor] = {
            "loss_qvalue": loss_q, "loss_actor": loss_actor, "loss_competitor": loss_comp,
        }
        if self.prior_in_forward:
            out["loss_prior"] = self._prior_loss(data)
        if not self.fixed_alpha:
            out["loss_alpha"] = self._alpha_loss(meta_actor)
        alpha = self._alpha
        out["alpha"] = alpha.mean()  # with one per component: their mean, and each below
        out["entropy"] = -meta_actor["log_prob"].mean()
        if self.alpha_per_component:
            parts = meta_actor["log_prob_components"].flatten(0, -2).mean(0)
            for k in range(self.action_dim):
                out[f"alpha_{k}"] = alpha[k]
                out[f"entropy_{k}"] = -parts[k]
        out.update(meta_q)
        out.update(meta_comp)
        return TensorDict(out, batch_size=[])
