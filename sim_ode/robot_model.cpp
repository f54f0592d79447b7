// URDF -> RobotModel. Only what this robot needs is accepted; anything else is an error naming the
// element, so a malformed model never silently simulates a different robot.
#include "robot_model.hpp"

#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include <tinyxml2.h>

namespace ffm {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("URDF " + path + ": " + what);
}

Vec3 parse_vec3(const std::string& path, const char* text, const std::string& where) {
  if (!text) fail(path, where + ": missing value");
  std::istringstream in(text);
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!(in >> v[i]) || !std::isfinite(v[i])) fail(path, where + ": expected three finite numbers, got '" + text + "'");
  }
  std::string rest;
  if (in >> rest) fail(path, where + ": expected three numbers, got '" + text + "'");
  return v;
}

double parse_double(const std::string& path, const tinyxml2::XMLElement* e, const char* attr, const std::string& where) {
  const char* text = e ? e->Attribute(attr) : nullptr;
  if (!text) fail(path, where + ": missing attribute '" + attr + "'");
  char* end = nullptr;
  double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !std::isfinite(v)) fail(path, where + ": attribute '" + attr + "' is not a finite number: '" + text + "'");
  return v;
}

void parse_origin(const std::string& path, const tinyxml2::XMLElement* parent, const std::string& where, Vec3* xyz, Mat3* rot) {
  *xyz = Vec3::Zero();
  *rot = Mat3::Identity();
  const tinyxml2::XMLElement* o = parent->FirstChildElement("origin");
  if (!o) return;
  if (o->Attribute("xyz")) *xyz = parse_vec3(path, o->Attribute("xyz"), where + " origin xyz");
  if (o->Attribute("rpy")) *rot = rpy_to_matrix(parse_vec3(path, o->Attribute("rpy"), where + " origin rpy"));
}

}  // namespace

Mat3 rpy_to_matrix(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Vec3::UnitX())).toRotationMatrix();
}

double RobotModel::total_mass() const {
  double m = 0.0;
  for (const Link& l : links) m += l.mass;
  return m;
}

RobotModel load_urdf(const std::string& path) {
  tinyxml2::XMLDocument doc;
  if (doc.LoadFile(path.c_str()) != tinyxml2::XML_SUCCESS) {
    fail(path, std::string("cannot read or parse XML: ") + (doc.ErrorStr() ? doc.ErrorStr() : "unknown error"));
  }
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (!robot) fail(path, "no <robot> element");

  struct RawLink { Link link; bool frame_only; };
  std::map<std::string, RawLink> raw_links;
  for (const auto* e = robot->FirstChildElement("link"); e; e = e->NextSiblingElement("link")) {
    const char* name = e->Attribute("name");
    if (!name || !*name) fail(path, "<link> without a name");
    const std::string where = std::string("link '") + name + "'";
    if (raw_links.count(name)) fail(path, where + " defined twice");
    RawLink r{};
    r.link.name = name;
    const auto* inertial = e->FirstChildElement("inertial");
    r.frame_only = (inertial == nullptr);
    if (inertial) {
      Vec3 com; Mat3 rot;
      parse_origin(path, inertial, where + " inertial", &com, &rot);
      r.link.com = com;
      r.link.mass = parse_double(path, inertial->FirstChildElement("mass"), "value", where + " mass");
      if (!(r.link.mass > 0.0)) fail(path, where + ": mass must be positive, got " + std::to_string(r.link.mass));
      const auto* in = inertial->FirstChildElement("inertia");
      if (!in) fail(path, where + ": <inertial> without <inertia>");
      Mat3 I;
      I << parse_double(path, in, "ixx", where + " inertia"), parse_double(path, in, "ixy", where + " inertia"), parse_double(path, in, "ixz", where + " inertia"),
           0, parse_double(path, in, "iyy", where + " inertia"), parse_double(path, in, "iyz", where + " inertia"),
           0, 0, parse_double(path, in, "izz", where + " inertia");
      I(1, 0) = I(0, 1); I(2, 0) = I(0, 2); I(2, 1) = I(1, 2);
      Eigen::SelfAdjointEigenSolver<Mat3> eig(I);
      const Vec3 ev = eig.eigenvalues();
      if (!(ev.minCoeff() > 0.0)) fail(path, where + ": inertia is not positive definite");
      // principal moments of a real body satisfy the triangle inequality
      if (ev[0] + ev[1] < ev[2] * (1.0 - 1e-9)) {
        fail(path, where + ": principal moments violate the triangle inequality (not a physical body)");
      }
      r.link.inertia = rot * I * rot.transpose();
    }
    for (const auto* c = e->FirstChildElement("collision"); c; c = c->NextSiblingElement("collision")) {
      Vec3 xyz; Mat3 rot;
      parse_origin(path, c, where + " collision", &xyz, &rot);
      const auto* g = c->FirstChildElement("geometry");
      if (!g) fail(path, where + ": <collision> without <geometry>");
      if (const auto* cyl = g->FirstChildElement("cylinder")) {
        const double radius = parse_double(path, cyl, "radius", where + " cylinder");
        const double length = parse_double(path, cyl, "length", where + " cylinder");
        if (!(radius > 0.0) || !(length > 0.0)) fail(path, where + ": cylinder radius and length must be positive");
        // read as a capsule: the segment is the cylinder's axis (its local z)
        r.link.has_capsule = true;
        r.link.capsule.p0 = xyz - rot.col(2) * (0.5 * length);
        r.link.capsule.p1 = xyz + rot.col(2) * (0.5 * length);
        r.link.capsule.radius = radius;
      } else if (const auto* box = g->FirstChildElement("box")) {
        const Vec3 size = parse_vec3(path, box->Attribute("size"), where + " box size");
        if (!(size.minCoeff() > 0.0)) fail(path, where + ": box size must be positive");
        if (!rot.isIdentity(1e-12)) fail(path, where + ": a rotated collision box is not supported");
        r.link.has_box = true;
        r.link.box.centre = xyz;
        r.link.box.half_extent = 0.5 * size;
      } else {
        fail(path, where + ": collision geometry must be <cylinder> (read as a capsule) or <box>");
      }
    }
    raw_links[name] = r;
  }

  struct RawJoint { Joint joint; std::string parent, child, type; };
  std::map<std::string, RawJoint> by_parent;  // a serial chain: each link is parent of at most one joint
  std::map<std::string, std::string> parent_of;
  for (const auto* e = robot->FirstChildElement("joint"); e; e = e->NextSiblingElement("joint")) {
    const char* name = e->Attribute("name");
    if (!name || !*name) fail(path, "<joint> without a name");
    const std::string where = std::string("joint '") + name + "'";
    RawJoint j{};
    j.joint.name = name;
    j.type = e->Attribute("type") ? e->Attribute("type") : "";
    if (j.type != "revolute" && j.type != "continuous" && j.type != "fixed") {
      fail(path, where + ": type '" + j.type + "' is not supported (revolute, continuous or fixed)");
    }
    const auto* p = e->FirstChildElement("parent");
    const auto* c = e->FirstChildElement("child");
    if (!p || !p->Attribute("link")) fail(path, where + ": missing <parent link=...>");
    if (!c || !c->Attribute("link")) fail(path, where + ": missing <child link=...>");
    j.parent = p->Attribute("link");
    j.child = c->Attribute("link");
    if (!raw_links.count(j.parent)) fail(path, where + ": parent link '" + j.parent + "' is not defined");
    if (!raw_links.count(j.child)) fail(path, where + ": child link '" + j.child + "' is not defined");
    if (parent_of.count(j.child)) fail(path, where + ": link '" + j.child + "' has two parent joints");
    if (by_parent.count(j.parent)) fail(path, where + ": link '" + j.parent + "' has two child joints (only a serial chain is supported)");
    parse_origin(path, e, where, &j.joint.origin_xyz, &j.joint.origin_rot);
    if (j.type != "fixed") {
      const auto* a = e->FirstChildElement("axis");
      j.joint.axis = a ? parse_vec3(path, a->Attribute("xyz"), where + " axis") : Vec3::UnitX();
      if (!(j.joint.axis.norm() > 1e-9)) fail(path, where + ": axis has zero length");
      j.joint.axis.normalize();
      j.joint.effort_limit = parse_double(path, e->FirstChildElement("limit"), "effort", where + " limit");
      if (!(j.joint.effort_limit > 0.0)) fail(path, where + ": effort limit must be positive");
    }
    parent_of[j.child] = j.parent;
    by_parent[j.parent] = j;
  }

  // The root is the one link without a parent: the free-floating base.
  std::string root;
  for (const auto& [name, r] : raw_links) {
    if (!parent_of.count(name)) {
      if (!root.empty()) fail(path, "two root links ('" + root + "' and '" + name + "'): the model must be one chain");
      root = name;
    }
  }
  if (root.empty()) fail(path, "no root link (the joints form a cycle)");
  if (raw_links[root].frame_only) fail(path, "root link '" + root + "' has no <inertial>: the base needs mass");

  RobotModel model;
  model.links.push_back(raw_links[root].link);
  std::string cur = root;
  while (by_parent.count(cur)) {
    const RawJoint& j = by_parent[cur];
    const RawLink& child = raw_links[j.child];
    if (j.type == "fixed") {
      if (!child.frame_only) fail(path, "joint '" + j.joint.name + "': a fixed joint may only carry a massless frame (the TCP)");
      if (by_parent.count(j.child)) fail(path, "joint '" + j.joint.name + "': the TCP frame must end the chain");
      model.tcp_parent = cur;
      model.tcp_xyz = j.joint.origin_xyz;
      model.tcp_rot = j.joint.origin_rot;
      break;
    }
    if (child.frame_only) fail(path, "link '" + j.child + "' has no <inertial>: every moving link needs mass");
    model.joints.push_back(j.joint);
    model.links.push_back(child.link);
    cur = j.child;
  }
  if (static_cast<int>(model.joints.size()) != kNumJoints) {
    fail(path, "expected " + std::to_string(kNumJoints) + " revolute joints in one chain from '" + root + "', found " + std::to_string(model.joints.size()));
  }
  if (model.tcp_parent.empty()) fail(path, "no fixed joint carrying the tool centre point after the last link");
  if (model.tcp_parent != model.links.back().name) fail(path, "the TCP must be attached to the last link");
  if (!model.links.front().has_box) fail(path, "base link '" + root + "' needs a <box> collision geometry");
  for (size_t i = 1; i < model.links.size(); ++i) {
    if (!model.links[i].has_capsule) fail(path, "link '" + model.links[i].name + "' needs a <cylinder> collision geometry (read as a capsule)");
  }
  return model;
}

}  // namespace ffm
