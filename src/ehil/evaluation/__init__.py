"""Evaluation: offline (Table III, ``offline``), lambda tuning on replayed demonstrations
(``lambda_tuning``) and closed-loop success in the world (``online``: Tables II, IV and V)."""
