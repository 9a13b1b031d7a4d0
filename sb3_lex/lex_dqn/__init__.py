from sb3_lex.lex_dqn.lex_dqn import LexDQN
from sb3_lex.lex_dqn.policies import CnnPolicy, LexDQNPolicy, LexQNetwork, MlpPolicy

__all__ = ["CnnPolicy", "LexDQN", "LexDQNPolicy", "LexQNetwork", "MlpPolicy"]
