"""Built-in solver cases for `specpoly solve --example NAME` (inputs only: the solver computes
every answer). Each is a dict in the CLI's JSON input format."""

# A concave mirror patch whose normals converge near (0, 0, 1); shared by two examples.
_CONCAVE = {
    "p": [[-1.0, -0.81, 0.04], [1.12, -0.68, 0.02], [0.07, 1.16, -0.01]],
    "n": [[1.07, 0.86, 0.96], [-1.2, 0.73, 0.98], [-0.07, -1.24, 1.01]],
}

EXAMPLES = {
    "mirror": {
        "description": "A flat mirror: exactly one path, the mirror-image construction.",
        "chain": "R",
        "triangles": [{"p": [[-2, -2, 0], [4, -2, 0], [-2, 4, 0]], "n": [[0, 0, 1], [0, 0, 1], [0, 0, 1]]}],
        "start": [0.0, 0.0, 1.0],
        "end": [1.0, 0.5, 2.0],
    },
    "concave": {
        "description": "A concave mirror with endpoints near its focus: three reflection paths.",
        "chain": "R",
        "triangles": [_CONCAVE],
        "start": [-0.48, 0.46, 0.57],
        "end": [0.46, -0.15, 0.32],
    },
    "pool": {
        "description": "A water surface (eta 1.33): the refracted path from a light to the pool floor.",
        "chain": "T",
        "triangles": [
            {"p": [[-3, -3, 0], [3, -3, 0], [0, 3, 0]], "n": [[0.05, 0, 1], [-0.05, 0.02, 1], [0, -0.04, 1]], "eta": 1.33}
        ],
        "start": [0.5, 0.2, 2.0],
        "end": [-0.3, 0.1, -1.0],
    },
    "flash": {
        "description": "Camera and light at one point over a curved mirror (coincident endpoints).",
        "chain": "R",
        "triangles": [_CONCAVE],
        "start": [0.1, 0.0, 0.8],
        "end": [0.1, 0.0, 0.8],
    },
    "periscope": {
        "description": "Two parallel mirrors (RR): one path, the double mirror-image construction.",
        "chain": "RR",
        "triangles": [
            {"p": [[-2, -2, 0], [4, -2, 0], [-2, 4, 0]], "n": [[0, 0, 1], [0, 0, 1], [0, 0, 1]]},
            {"p": [[-2, -2, 1], [-2, 4, 1], [4, -2, 1]], "n": [[0, 0, -1], [0, 0, -1], [0, 0, -1]]},
        ],
        "start": [0.0, 0.0, 0.3],
        "end": [1.5, 0.5, 0.6],
    },
    "slab": {
        "description": "A glass slab (eta 1.5, TT): light in through the top face, out through the bottom.",
        "chain": "TT",
        "triangles": [
            {"p": [[-3, -3, 0], [3, -3, 0], [0, 3, 0]], "n": [[0, 0, 1], [0, 0, 1], [0, 0, 1]], "eta": 1.5},
            {"p": [[-3, -3, -0.5], [0, 3, -0.5], [3, -3, -0.5]], "n": [[0, 0, -1], [0, 0, -1], [0, 0, -1]],
             "eta": 1.5},
        ],
        "start": [0.2, 0.1, 1.0],
        "end": [0.9, -0.4, -1.5],
    },
    "curved-pair": {
        "description": "Two curved mirrors (RR): four paths; Newton from the centroids finds none.",
        "chain": "RR",
        "triangles": [
            {"p": [[0.23, -0.69, 0.0], [0.77, -0.09, 0.0], [-0.42, 0.77, 0.0]],
             "n": [[-0.06, 2.01, 1.14], [-1.39, 0.19, 0.99], [1.67, -2.25, 1.15]]},
            {"p": [[-0.53, -0.22, 0.69], [0.91, -0.72, 0.81], [0.97, 0.78, 0.8]],
             "n": [[1.4, 0.23, -1.11], [-0.54, 1.1, -1.31], [-0.44, -1.06, -0.98]]},
        ],
        "start": [0.2, -0.02, 0.59],
        "end": [1.9, 0.05, -0.93],
    },
}
