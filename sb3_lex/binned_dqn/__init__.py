from sb3_lex.binned_dqn.binned_dqn import BinnedDQN
from sb3_lex.binned_dqn.policies import BinnedDQNPolicy, BinnedQNetwork, CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["BinnedDQN", "BinnedDQNPolicy", "BinnedQNetwork", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
