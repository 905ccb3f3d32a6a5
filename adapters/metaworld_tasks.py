"""MetaWorld's 50 tasks as faea lists them: each one's instruction and its difficulty category (static, so
listing tasks imports nothing)."""

from __future__ import annotations

# Difficulty categories of Seo et al. (2022), which the FAEA paper reports MetaWorld by.
_CATEGORIES = {
    "easy": (
        "button-press-v3 button-press-topdown-v3 button-press-topdown-wall-v3 button-press-wall-v3 "
        "coffee-button-v3 dial-turn-v3 door-close-v3 door-lock-v3 door-open-v3 door-unlock-v3 "
        "drawer-close-v3 drawer-open-v3 faucet-close-v3 faucet-open-v3 handle-press-v3 "
        "handle-press-side-v3 handle-pull-v3 handle-pull-side-v3 lever-pull-v3 plate-slide-v3 "
        "plate-slide-back-v3 plate-slide-back-side-v3 plate-slide-side-v3 reach-v3 reach-wall-v3 "
        "window-close-v3 window-open-v3 peg-unplug-side-v3"
    ),
    "medium": (
        "basketball-v3 bin-picking-v3 box-close-v3 coffee-pull-v3 coffee-push-v3 hammer-v3 "
        "peg-insert-side-v3 push-wall-v3 soccer-v3 sweep-v3 sweep-into-v3"
    ),
    "hard": "assembly-v3 hand-insert-v3 pick-out-of-hole-v3 pick-place-v3 push-v3 push-back-v3",
    "very_hard": "shelf-place-v3 disassemble-v3 stick-pull-v3 stick-push-v3 pick-place-wall-v3",
}
CATEGORY_OF = {task: category for category, names in _CATEGORIES.items() for task in names.split()}

INSTRUCTIONS = {
    "assembly-v3": "pick up the nut and place it onto the peg",
    "basketball-v3": "pick up the ball and dunk it into the basket",
    "bin-picking-v3": "pick the cube from one bin and place it into the other bin",
    "box-close-v3": "pick up the box lid and place it onto the box",
    "button-press-topdown-v3": "press the button from the top",
    "button-press-topdown-wall-v3": "press the button from the top, with a short wall in the way",
    "button-press-v3": "press the button from the front",
    "button-press-wall-v3": "press the button from the front, with a short wall in the way",
    "coffee-button-v3": "push the button on the coffee machine",
    "coffee-pull-v3": "pull the mug out from under the coffee machine to the goal",
    "coffee-push-v3": "push the mug under the coffee machine to the goal",
    "dial-turn-v3": "rotate the dial 180 degrees",
    "disassemble-v3": "pick the nut off the peg",
    "door-close-v3": "close the door with its revolving joint",
    "door-lock-v3": "lock the door by rotating the lock clockwise",
    "door-open-v3": "open the door with its revolving joint",
    "door-unlock-v3": "unlock the door by rotating the lock counter-clockwise",
    "drawer-close-v3": "push the drawer closed",
    "drawer-open-v3": "pull the drawer open",
    "faucet-close-v3": "rotate the faucet handle clockwise to close it",
    "faucet-open-v3": "rotate the faucet handle counter-clockwise to open it",
    "hammer-v3": "hammer the screw (nail) into the wall",
    "hand-insert-v3": "insert the gripper into the hole",
    "handle-press-side-v3": "press the handle down sideways",
    "handle-press-v3": "press the handle down",
    "handle-pull-side-v3": "pull the handle up sideways",
    "handle-pull-v3": "pull the handle up",
    "lever-pull-v3": "pull the lever up",
    "peg-insert-side-v3": "insert the peg sideways into the hole",
    "peg-unplug-side-v3": "unplug the peg sideways from the hole",
    "pick-out-of-hole-v3": "pick up the peg out of the hole and lift it to the goal",
    "pick-place-v3": "pick up the puck and place it at the goal",
    "pick-place-wall-v3": "pick up the puck and place it at the goal, over a wall",
    "plate-slide-back-side-v3": "slide the plate sideways back out of the cabinet",
    "plate-slide-back-v3": "slide the plate back out of the cabinet",
    "plate-slide-side-v3": "slide the plate sideways into the cabinet",
    "plate-slide-v3": "slide the plate into the cabinet",
    "push-back-v3": "push the puck back to the goal",
    "push-v3": "push the puck to the goal",
    "push-wall-v3": "push the puck to the goal, around a wall",
    "reach-v3": "reach the goal position with the hand",
    "reach-wall-v3": "reach the goal position with the hand, over a wall",
    "shelf-place-v3": "pick up the puck and place it onto the shelf",
    "soccer-v3": "kick the soccer ball into the goal",
    "stick-pull-v3": "grasp the stick and use it to pull the box to the goal",
    "stick-push-v3": "grasp the stick and use it to push the box to the goal",
    "sweep-into-v3": "sweep the puck into the hole",
    "sweep-v3": "sweep the puck off the table",
    "window-close-v3": "push the window closed",
    "window-open-v3": "push the window open",
}
