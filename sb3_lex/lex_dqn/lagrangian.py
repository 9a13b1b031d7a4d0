"""The return-level rule's old import path: it lives in :mod:`sb3_lex.common.lagrangian`, shared by LexDQN and
LexSAC (models saved before the move pickle their state under this name)."""

from sb3_lex.common.lagrangian import LagrangianState as LagrangianState
from sb3_lex.common.lagrangian import first_order_weights as first_order_weights
from sb3_lex.common.lagrangian import update_lagrangian as update_lagrangian
