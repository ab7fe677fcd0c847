"""The suite as a whole: launch profiles, the process launcher (``gear-dynamics up``) and the
run report of a recorded live run."""
