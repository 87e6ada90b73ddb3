#include "rsi_graph.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <utility>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <tinyxml2.h>
#include <unistd.h>

namespace binpick::twin {

namespace {

std::string Number(double v, bool integer) {
  char b[64];
  if (integer)
    std::snprintf(b, sizeof b, "%ld", std::lround(v));
  else
    std::snprintf(b, sizeof b, "%.4f", v);
  return b;
}

}  // namespace

RsiGraph::RsiGraph(const VirtualControllerOptions& options, RsiIo io)
    : o_(options),
      io_(io),
      max_late_(options.max_late),
      max_late_percent_(options.max_late_percent),
      field_of_view_(options.field_of_view) {}

RsiGraph::~RsiGraph() { Close(); }

void RsiGraph::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool RsiGraph::Connect() {
  Close();           // a second ST_ETHERNET starts over
  outage_left_ = 0;  // and a new connection owes nothing of the old one's outage
  held_back_.clear();
  sockaddr_in local{};
  local.sin_family = AF_INET;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(o_.pc_port));
  if (::inet_pton(AF_INET, o_.local_address.c_str(), &local.sin_addr) != 1 ||
      ::inet_pton(AF_INET, o_.pc_address.c_str(), &addr.sin_addr) != 1) {
    return false;
  }
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) return false;
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0 ||
      ::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    Close();
    return false;
  }
  const int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  // RSI's first frame after connecting is empty.
  const char empty[] = "<Rob Type=\"KUKA\"></Rob>\r\n";
  ::send(fd_, empty, sizeof empty - 1, MSG_NOSIGNAL);
  return true;
}

// Reads the Ethernet object's configuration; "" or what is wrong with it.
std::string RsiGraph::LoadConfig(const std::string& name) {
  const std::filesystem::path file = std::filesystem::path(o_.rsi_config_dir) / name;
  tinyxml2::XMLDocument doc;
  if (doc.LoadFile(file.string().c_str()) != tinyxml2::XML_SUCCESS)
    return file.string() + ": " + (doc.ErrorStr() ? doc.ErrorStr() : "cannot be read");
  const tinyxml2::XMLElement* root = doc.FirstChildElement("ROOT");
  const tinyxml2::XMLElement* config = root ? root->FirstChildElement("CONFIG") : nullptr;
  if (!config) return file.string() + ": no <ROOT><CONFIG>";
  const auto text = [&](const char* tag) -> std::string {
    const tinyxml2::XMLElement* e = config->FirstChildElement(tag);
    return e && e->GetText() ? e->GetText() : "";
  };
  in_addr ip{};
  if (::inet_pton(AF_INET, text("IP_NUMBER").c_str(), &ip) != 1)
    return file.string() + ": IP_NUMBER '" + text("IP_NUMBER") + "' is not an IPv4 address";
  const std::string port = text("PORT");
  if (port.empty() || port.find_first_not_of("0123456789") != std::string::npos ||
      std::stol(port) < 1 || std::stol(port) > 65535)
    return file.string() + ": PORT '" + port + "' is not a port number";
  if (text("PROTOCOL") != "TCP")
    return file.string() + ": PROTOCOL '" + text("PROTOCOL") +
           "': the twin speaks TCP (PROTOCOL.md)";
  if (text("ONLYSEND") == "TRUE") return file.string() + ": ONLYSEND TRUE: the PC must answer";
  sen_type_ = text("SENTYPE");
  send_.clear();
  receive_.clear();
  for (const auto& [section, list] :
       {std::pair<const char*, std::vector<Element>*>{"SEND", &send_}, {"RECEIVE", &receive_}}) {
    const tinyxml2::XMLElement* s = root->FirstChildElement(section);
    const tinyxml2::XMLElement* elements = s ? s->FirstChildElement("ELEMENTS") : nullptr;
    if (!elements) return file.string() + ": no <" + section + "><ELEMENTS>";
    for (const tinyxml2::XMLElement* e = elements->FirstChildElement("ELEMENT"); e;
         e = e->NextSiblingElement("ELEMENT")) {
      Element el;
      el.tag = e->Attribute("TAG") ? e->Attribute("TAG") : "";
      el.type = e->Attribute("TYPE") ? e->Attribute("TYPE") : "";
      const std::string indx = e->Attribute("INDX") ? e->Attribute("INDX") : "";
      el.hold = e->Attribute("HOLDON") && std::string(e->Attribute("HOLDON")) == "1";
      if (el.tag.empty()) return file.string() + ": an ELEMENT without TAG in " + section;
      if (indx == "INTERNAL") {
        if (!el.tag.starts_with("DEF_"))
          return file.string() + ": " + el.tag + ": INDX INTERNAL is for the DEF_ tags";
      } else {
        if (indx.empty() || indx.find_first_not_of("0123456789") != std::string::npos ||
            std::stoi(indx) < 1 || std::stoi(indx) > 64)
          return file.string() + ": " + el.tag + ": INDX '" + indx + "' is not 1..64";
        el.index = std::stoi(indx);
        if (el.tag.find('.') == std::string::npos)
          return file.string() + ": " + el.tag + ": a TAG is Element.Attribute";
      }
      list->push_back(el);
    }
  }
  return "";
}

// The value of an object's output (1-based) this cycle.
double RsiGraph::Output(int handle, int output) {
  const auto it = objects_.find(handle);
  if (it == objects_.end()) return 0;
  const Object& obj = it->second;
  if (obj.type == "ETHERNET") return received_[output];
  if (output != 1) return 0;
  if (obj.type == "ANAIN") return 0;  // no analog inputs in the cell
  std::map<int, bool>& io = obj.type == "DIGIN" ? io_.in : io_.out;
  if (obj.width == 0) return io[obj.index] ? 1 : 0;
  const int bits = obj.width == 1 ? 8 : 16;
  const int first = (obj.index - 1) * 8 + 1;
  long v = 0;
  for (int b = 0; b < bits; ++b)
    if (io[first + b]) v |= 1L << b;
  return static_cast<double>(v);
}
// The Ethernet object's input `k`: what is linked to it, else 0.
double RsiGraph::Input(int k) {
  for (const Link& l : links_)
    if (l.to == ethernet_ && l.input == k) return Output(l.from, l.output);
  return 0;
}

// The <Rob> of the configuration's SEND elements.
std::string RsiGraph::FormatRob(const hw::Kr5Kinematics& kinematics, const hw::Joints& q) {
  const hw::KukaPose k = hw::ToKuka(kinematics.Forward(q));
  std::string x = "<Rob Type=\"KUKA\">";
  std::vector<std::pair<std::string, std::string>> groups;  // element -> attributes
  const auto attribute = [&](const std::string& element, const std::string& text) {
    for (auto& [e, a] : groups)
      if (e == element) {
        a += text;
        return;
      }
    groups.emplace_back(element, text);
  };
  for (const Element& e : send_) {
    if (e.tag == "DEF_RIst") {
      const double v[6] = {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg};
      const char* n[6] = {"X", "Y", "Z", "A", "B", "C"};
      std::string a;
      for (int i = 0; i < 6; ++i) a += std::string(" ") + n[i] + "=\"" + Number(v[i], false) + "\"";
      attribute("RIst", a);
    } else if (e.tag == "DEF_AIPos") {
      std::string a;
      for (int i = 0; i < hw::kNumJoints; ++i)
        a += " A" + std::to_string(i + 1) + "=\"" + Number(hw::RadToDeg(q[i]), false) + "\"";
      attribute("AIPos", a);
    } else if (e.tag == "DEF_Delay") {
      attribute("Delay", " D=\"" + std::to_string(late_in_row_) + "\"");
    } else if (e.index > 0) {
      const std::size_t dot = e.tag.find('.');
      attribute(e.tag.substr(0, dot), " " + e.tag.substr(dot + 1) + "=\"" +
                                          Number(Input(e.index), e.type != "DOUBLE") + "\"");
    }
  }
  for (const auto& [e, a] : groups) x += "<" + e + a + "/>";
  x += "<IPOC>" + std::to_string(ipoc_) + "</IPOC></Rob>\r\n";
  return x;
}

// Takes a <Sen> into the Ethernet object's outputs by its RECEIVE elements. False when it is
// not an answer to `expected` (garbage, another Type, an old IPOC): late.
bool RsiGraph::TakeSen(std::string_view document, std::uint64_t expected) {
  tinyxml2::XMLDocument doc;
  if (doc.Parse(document.data(), document.size()) != tinyxml2::XML_SUCCESS) return false;
  const tinyxml2::XMLElement* root = doc.FirstChildElement("Sen");
  if (!root) return false;
  const char* type = root->Attribute("Type") ? root->Attribute("Type") : root->Attribute("TYPE");
  if (!sen_type_.empty() && (!type || sen_type_ != type)) return false;
  const tinyxml2::XMLElement* ipoc_element = root->FirstChildElement("IPOC");
  if (!ipoc_element || !ipoc_element->GetText()) return false;
  if (std::strtoull(ipoc_element->GetText(), nullptr, 10) != expected) return false;
  for (const Element& e : receive_) {
    if (e.index == 0) continue;
    const std::size_t dot = e.tag.find('.');
    const tinyxml2::XMLElement* el = root->FirstChildElement(e.tag.substr(0, dot).c_str());
    double v = 0;
    if (el &&
        el->QueryDoubleAttribute(e.tag.substr(dot + 1).c_str(), &v) == tinyxml2::XML_SUCCESS &&
        std::isfinite(v)) {
      received_[e.index] = v;
    } else if (!e.hold) {
      received_[e.index] = 0;
    }
  }
  return true;
}

// The mapping objects_: the Ethernet object's outputs into $SEN_PREA / $SEN_PINT.
void RsiGraph::Map() {
  for (const auto& [h, obj] : objects_) {
    if (obj.type == "MAP2SEN_PREA") io_.sen[obj.target] = Output(obj.source, obj.source_output);
    if (obj.type == "MAP2SEN_PINT")
      io_.sen_int[obj.target] =
          static_cast<int>(std::lround(Output(obj.source, obj.source_output)));
  }
}

bool RsiGraph::CountLate(bool late, std::string* why) {
  late_in_row_ = late ? late_in_row_ + 1 : 0;
  const std::size_t n = static_cast<std::size_t>(std::max(1, field_of_view_));
  if (late_window_.size() != n) {
    late_window_.assign(n, false);
    window_next_ = window_late_ = 0;
  }
  if (late_window_[window_next_]) --window_late_;
  late_window_[window_next_] = late;
  if (late) ++window_late_;
  window_next_ = (window_next_ + 1) % n;
  if (late_in_row_ > max_late_) {
    *why = "ERX: Defined timeout limit was reached (" + std::to_string(late_in_row_) +
           " late answers in a row, eERXmaxLatePackages " + std::to_string(max_late_) + ")";
    return false;
  }
  if (100.0 * static_cast<double>(window_late_) / static_cast<double>(n) > max_late_percent_) {
    char percent[32];
    std::snprintf(percent, sizeof percent, "%g", max_late_percent_);
    *why = "ERX: Defined timeout limit was reached (" + std::to_string(window_late_) +
           " late answers of the last " + std::to_string(n) + ", eERXmaxLateInPercent " + percent +
           ")";
    return false;
  }
  return true;
}

// One exchange: our <Rob>, the PC's <Sen>. False when the link is gone or past the late limit
// (`why` says which).
bool RsiGraph::Exchange(const hw::Kr5Kinematics& kinematics, const hw::Joints& q, std::string* why,
                        std::chrono::steady_clock::time_point cycle_began) {
  ++ipoc_;
  std::string text = FormatRob(kinematics, q);
  if (outage_left_ > 0) {
    // The link is down: what is written waits in the socket's queue; no answer can come.
    --outage_left_;
    held_back_ += text;
    return CountLate(true, why);
  }
  if (!held_back_.empty()) text = std::exchange(held_back_, {}) + text;  // the backlog, then this
  if (::send(fd_, text.data(), text.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(text.size())) {
    *why = "the PC closed the RSI connection";
    return false;
  }
  const auto sent = std::chrono::steady_clock::now();
  const auto deadline =
      sent + (o_.lock_step
                  ? std::chrono::milliseconds(2000)
                  : std::chrono::microseconds(static_cast<long>(o_.cycle_s * 1e6 * 11 / 12)));
  bool answered = false;
  while (!answered) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(std::max<long>(0, left.count()))) <= 0) break;
    char chunk[2048];
    const ssize_t got = ::recv(fd_, chunk, sizeof chunk, 0);
    if (got <= 0) {
      *why = "the PC closed the RSI connection";
      return false;
    }
    framer_.Append({chunk, static_cast<std::size_t>(got)});
    while (auto doc = framer_.Next()) {
      if (!TakeSen(*doc, ipoc_)) continue;  // garbage or an old answer: late
      hw::rsi::SenFrame sen_frame;
      if (hw::rsi::ParseSen(*doc, &sen_frame) == hw::rsi::ParseStatus::kOk)
        pc_command_ = sen_frame.command;
      answered = true;
    }
  }
  if (!answered) {
    // What a KRC2 shows only as a counter; the twin says when, to tell its own hiccups (a cycle
    // that began late) from the PC's.
    const double began_late_ms =
        cycle_began.time_since_epoch().count() == 0
            ? 0
            : std::chrono::duration<double, std::milli>(sent - cycle_began).count();
    spdlog::warn(
        "virtual KRC: no answer to IPOC {} within {:.1f} ms (the <Rob> went out {:.1f} ms "
        "into its cycle)",
        ipoc_, o_.cycle_s * 1e3 * 11 / 12, began_late_ms);
  }
  if (!CountLate(!answered, why)) return false;
  Map();
  return true;
}

bool RsiGraph::Call(const std::string& name, std::vector<krl::Value>& args, krl::Value* result) {
  const auto rsi = [&](const char* value) {
    result->type = krl::Value::Type::kEnum;
    result->text = std::string("#") + value;
    return true;
  };
  const auto arg = [&](std::size_t i) {
    if (i >= args.size() || args[i].type == krl::Value::Type::kVoid)
      throw krl::KrlError(name + ": argument " + std::to_string(i + 1) + " is missing");
    return static_cast<int>(std::lround(args[i].Number()));
  };
  const auto create = [&](Object obj) {
    const int handle = next_handle_++;
    objects_[handle] = std::move(obj);
    args[0] = krl::Value::Int(handle);
    return rsi("RSIOK");
  };
  if (!name.starts_with("ST_")) return false;
  if (name == "ST_ETHERNET") {
    if (args.size() < 3 || args[2].type != krl::Value::Type::kString)
      throw krl::KrlError("ST_ETHERNET needs (handle, container, \"file.xml\")");
    if (ethernet_) return rsi("RSIALLOBJUSED");  // one Ethernet object at a time
    // No such file in the INIT folder: the error value, for the program to check. A file that
    // is there but wrong stops the program with what is wrong in it.
    std::error_code exists_error;
    if (!std::filesystem::is_regular_file(std::filesystem::path(o_.rsi_config_dir) / args[2].text,
                                          exists_error))
      return rsi("RSIFILENOTFOUND");
    const std::string problem = LoadConfig(args[2].text);
    if (!problem.empty()) throw krl::KrlError("RSI: Error in function <ST_ETHERNET>: " + problem);
    if (!Connect()) return rsi("RSIINVPARAM");
    Object obj;
    obj.type = "ETHERNET";
    create(obj);
    ethernet_ = static_cast<int>(std::lround(args[0].Number()));
    return rsi("RSIOK");
  }
  if (name == "ST_MAP2SEN_PREA" || name == "ST_MAP2SEN_PINT") {
    Object obj;
    obj.type = name.substr(3);
    obj.source = arg(2);
    obj.source_output = arg(3);
    obj.target = arg(4);
    const auto source = objects_.find(obj.source);
    if (source == objects_.end()) return rsi("RSIINVOBJID");
    if (obj.target < 1 || obj.target > 20) return rsi("RSIINVPARAM");
    if (source->second.type == "ETHERNET") {
      const bool known = std::any_of(receive_.begin(), receive_.end(), [&](const Element& e) {
        return e.index == obj.source_output;
      });
      if (!known) return rsi("RSIINVPARAM");  // no RECEIVE element has that index
    } else if (obj.source_output != 1) {
      return rsi("RSIINVPARAM");
    }
    return create(obj);
  }
  if (name == "ST_DIGIN" || name == "ST_DIGOUT" || name == "ST_ANAIN") {
    Object obj;
    obj.type = name.substr(3);
    obj.index = arg(2);
    obj.width = name == "ST_ANAIN" ? 0 : arg(3);
    if (obj.index < 1 || obj.width < 0 || obj.width > 2) return rsi("RSIINVPARAM");
    return create(obj);
  }
  if (name == "ST_ANAOUT") return rsi("RSIINVOBJTYPE");
  if (name == "ST_NEWLINK") {
    const Link l{arg(0), arg(1), arg(2), arg(3)};
    const auto from = objects_.find(l.from);
    const auto to = objects_.find(l.to);
    if (from == objects_.end() || to == objects_.end()) return rsi("RSIINVOBJID");
    // Only the Ethernet object has inputs here; its inputs are the SEND elements' indices.
    if (to->second.type != "ETHERNET") return rsi("RSIINVPARAM");
    const bool known = std::any_of(send_.begin(), send_.end(),
                                   [&](const Element& e) { return e.index == l.input; });
    if (!known) return rsi("RSIINVPARAM");
    if (from->second.type == "ETHERNET" || l.output != 1) return rsi("RSIINVPARAM");
    links_.push_back(l);
    return rsi("RSIOK");
  }
  if (name == "ST_SETPARAM") {
    const int h = arg(0), param = arg(1);
    const auto obj = objects_.find(h);
    if (obj == objects_.end()) return rsi("RSIINVOBJID");
    if (obj->second.type != "ETHERNET") return rsi("RSIINVPARAM");
    const double v = args.size() > 2 ? args[2].Number() : 0;
    switch (param) {
      case kMaxLatePackages:
        if (v < 0) return rsi("RSIINVPARAM");
        max_late_ = static_cast<int>(std::lround(v));
        break;
      case kMaxLateInPercent:
        if (v < 0 || v > 100) return rsi("RSIINVPARAM");
        max_late_percent_ = v;
        break;
      case kMaxFieldOfView:
        if (v < 1) return rsi("RSIINVPARAM");
        field_of_view_ = static_cast<int>(std::lround(v));
        break;
      case kFastCycle:
        if (v != 0) return rsi("RSIINVPARAM");  // the twin answers in the normal cycle only
        break;
      case kErrorFlag:
      case kPrecision:
        break;
      default:
        return rsi("RSIINVPARAM");
    }
    return rsi("RSIOK");
  }
  if (name == "ST_ON" || name == "ST_ON1") {
    if (!ethernet_) return rsi("RSINOTINIT");
    if (on_) return rsi("RSIISON");
    on_ = true;
    return rsi("RSIOK");
  }
  if (name == "ST_OFF") {
    if (!on_) return rsi("RSIISOFF");
    on_ = false;
    return rsi("RSIOK");
  }
  if (name == "ST_SKIPSENS") return rsi("RSIOK");
  if (name == "ST_DELOBJ") {
    const int h = arg(0);
    if (!objects_.erase(h)) return rsi("RSIINVOBJID");
    std::erase_if(links_, [&](const Link& l) { return l.from == h || l.to == h; });
    if (h == ethernet_) {
      ethernet_ = 0;
      on_ = false;
      Close();
    }
    return rsi("RSIOK");
  }
  return false;
}

}  // namespace binpick::twin
