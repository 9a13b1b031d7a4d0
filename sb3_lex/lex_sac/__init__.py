from sb3_lex.lex_sac.lex_sac import LexSAC
from sb3_lex.lex_sac.policies import CnnPolicy, LexContinuousCritic, LexSACPolicy, MlpPolicy

__all__ = ["CnnPolicy", "LexContinuousCritic", "LexSAC", "LexSACPolicy", "MlpPolicy"]
