"""Planar pushing as a shortest path in a graph of convex sets (seed talk 000).

A disk pusher moves a polygonal slider on a table. Each contact mode (pusher sticking
on face i, or pusher moving freely in a collision-free region around the slider) is a
vertex of a graph; its quasi-static dynamics are a QCQP relaxed to a spectrahedron.
"""
