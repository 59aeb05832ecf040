"""The coordination methods: closed forms (``nsb``, ``strict``) and QP-based (``hqp``, ``weighted``)."""
