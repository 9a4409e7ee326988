"""Feature extractors for SB3 policies beyond `MlpPolicy`'s flat input, named in a run's
`policy_kwargs` (`features_extractor_class=ContactGatedExtractor`)."""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from hopper_env.envs.core import OBS_INDEX


class ContactGatedExtractor(BaseFeaturesExtractor):
    """The observation three times: as it is, masked to the steps in contact with the
    ground, and masked to the steps in flight. The network after it then has first-layer
    weights of its own for stance and for flight, where the analytic controller's torque
    comes from different laws (eq 18 on the launch reference, eqs 19-20 in flight), so
    that fitting one does not cost the fit of the other. The contact switch is read at
    `contact_index`; under `VecNormalize` its normalised value is positive exactly when
    it is 1."""

    def __init__(self, observation_space: spaces.Box, contact_index: int = OBS_INDEX["contact"]) -> None:
        d = int(observation_space.shape[0])
        if not 0 <= contact_index < d:
            raise ValueError(f"contact_index {contact_index} is outside the observation ({d} components)")
        super().__init__(observation_space, features_dim=3 * d)
        self.contact_index = contact_index

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        k = self.contact_index
        stance = (observations[:, k : k + 1] > 0).to(observations.dtype)
        return torch.cat([observations, stance * observations, (1 - stance) * observations], dim=1)
