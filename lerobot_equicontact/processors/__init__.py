"""World <-> end-effector frame processing: pure batched functions (:mod:`.frames`), LeRobot
processor steps registered under ``equicontact/`` (:mod:`.steps` on tensors,
:mod:`.robot_processors` on the named float dicts of LeRobot's robot loops), and the deployment
pipelines for the simulator and real arms (:mod:`.env_processors`, :mod:`.robot_processors`).
"""
