"""The suite's problem files (:mod:`mixopt.studies.suite`), each number with its reason."""
