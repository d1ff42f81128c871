#!/usr/bin/env python3
"""Prints the rigid-body table of the built-in ANYmal C (robots/anymal_c.cc) from a URDF.

Provenance script for the numbers in robots/anymal_c.cc; not part of the build. It lumps every
fixed-joint link into its nearest moving ancestor (mass, centre of mass and rotational inertia
combined exactly by the parallel-axis theorem) and re-expresses each moving body in a frame whose
origin is its joint's origin and whose orientation equals the base orientation in the zero
configuration. In that frame a joint's placement is a pure translation and its axis is a unit
vector in the parent's coordinates.

    python3 tools/anymal_c_table.py ../shared/reference/anymal_c.urdf
"""
import math
import sys
import xml.etree.ElementTree as ET


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def matvec(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def rpy_to_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = [[1, 0, 0], [0, cr, -sr], [0, sr, cr]]
    ry = [[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]
    rz = [[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]
    return matmul(rz, matmul(ry, rx))  # URDF: R = Rz(yaw) Ry(pitch) Rx(roll)


def parse_origin(elem):
    origin = elem.find("origin") if elem is not None else None
    xyz = [0.0, 0.0, 0.0]
    rpy = [0.0, 0.0, 0.0]
    if origin is not None:
        xyz = [float(s) for s in origin.get("xyz", "0 0 0").split()]
        rpy = [float(s) for s in origin.get("rpy", "0 0 0").split()]
    return rpy_to_matrix(*rpy), xyz


def compose(pose_a, pose_b):  # X_AC = X_AB * X_BC
    r_a, p_a = pose_a
    r_b, p_b = pose_b
    return matmul(r_a, r_b), [p_a[i] + matvec(r_a, p_b)[i] for i in range(3)]


def main(path):
    root = ET.parse(path).getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    joints = root.findall("joint")
    parent_joint = {j.find("child").get("link"): j for j in joints}
    root_link = next(name for name in links if name not in parent_joint)

    # World pose of every link at q = 0 and the moving body it is lumped into.
    pose, owner = {root_link: ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], [0.0, 0.0, 0.0])}, {root_link: root_link}
    order = [root_link]
    while len(order) < len(links):
        for j in joints:
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
            if parent in pose and child not in pose:
                pose[child] = compose(pose[parent], parse_origin(j))
                owner[child] = child if j.get("type") != "fixed" else owner[parent]
                order.append(child)

    bodies = [root_link] + [j.find("child").get("link") for j in joints if j.get("type") == "revolute"]
    for body in bodies:
        # Lumped inertia about the body frame origin, in world-aligned axes.
        origin = pose[body][1]
        mass, first_moment = 0.0, [0.0, 0.0, 0.0]
        inertia_o = [[0.0] * 3 for _ in range(3)]
        for link in order:
            inertial = links[link].find("inertial")
            if owner[link] != body or inertial is None:
                continue
            m = float(inertial.find("mass").get("value"))
            r_li, p_li = compose(pose[link], parse_origin(inertial))
            i = inertial.find("inertia")
            ixx, ixy, ixz, iyy, iyz, izz = (float(i.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
            i_local = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
            i_world = matmul(r_li, matmul(i_local, transpose(r_li)))
            c = [p_li[k] - origin[k] for k in range(3)]
            cc = sum(x * x for x in c)
            for a in range(3):
                for b in range(3):
                    inertia_o[a][b] += i_world[a][b] + m * ((cc if a == b else 0.0) - c[a] * c[b])
            mass += m
            first_moment = [first_moment[k] + m * c[k] for k in range(3)]
        com = [x / mass for x in first_moment]
        cc = sum(x * x for x in com)
        inertia_c = [[inertia_o[a][b] - mass * ((cc if a == b else 0.0) - com[a] * com[b]) for b in range(3)]
                     for a in range(3)]
        print(f"// {body}")
        print(f"mass = {mass:.12g}")
        print("com = {" + ", ".join(f"{x:.12g}" for x in com) + "}")
        print("inertia_com (xx yy zz xy xz yz) = {" + ", ".join(
            f"{x:.12g}" for x in (inertia_c[0][0], inertia_c[1][1], inertia_c[2][2], inertia_c[0][1],
                                   inertia_c[0][2], inertia_c[1][2])) + "}")
        if body != root_link:
            j = parent_joint[body]
            parent_body = owner[j.find("parent").get("link")]
            r_wj = pose[body][0]
            axis = matvec(r_wj, [float(s) for s in j.find("axis").get("xyz").split()])
            offset = [pose[body][1][k] - pose[parent_body][1][k] for k in range(3)]
            lim = j.find("limit")
            print(f"joint {j.get('name')} parent {parent_body}")
            print("  offset = {" + ", ".join(f"{x:.12g}" for x in offset) + "}")
            print("  axis = {" + ", ".join(f"{x:.12g}" for x in axis) + "}")
            print(f"  limits lower {lim.get('lower')} upper {lim.get('upper')} effort {lim.get('effort')} "
                  f"velocity {lim.get('velocity')}")
    for link in order:
        for col in links[link].findall("collision"):
            g = col.find("geometry")[0]
            r, p = compose(pose[link], parse_origin(col))
            o = pose[owner[link]][1]
            print(f"collision of {owner[link]} ({link}): {g.tag} {g.attrib} centre "
                  + " ".join(f"{p[k] - o[k]:.12g}" for k in range(3))
                  + " R " + " ".join(f"{x:.6g}" for row in r for x in row))
    print("total mass", sum(float(l.find("inertial").find("mass").get("value")) for l in links.values()
                            if l.find("inertial") is not None))


if __name__ == "__main__":
    main(sys.argv[1])
