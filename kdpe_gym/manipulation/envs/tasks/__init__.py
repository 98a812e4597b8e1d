"""robosuite 1.5 tasks that kdpe-gym defines itself: MimicGen's Coffee, StackThree and
ThreePieceAssembly rebuilt from primitive geometry.

Importing this package defines the task classes, and robosuite's metaclass registers each under
its class name, so ``robosuite.make("Coffee", robots="Panda", ...)`` works afterwards.
"""

from kdpe_gym.manipulation.envs.tasks.coffee import Coffee
from kdpe_gym.manipulation.envs.tasks.stack_three import StackThree
from kdpe_gym.manipulation.envs.tasks.three_piece_assembly import ThreePieceAssembly

__all__ = ["Coffee", "StackThree", "ThreePieceAssembly"]
