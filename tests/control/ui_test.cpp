// The operator page's pieces that need no network: the hub (latest state per topic, a client's
// queue bounded by superseding), the token rules, the address option, the request paths, and the
// point cloud thinned for the browser.
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <binpick/hw/errors.hpp>

#include "ui_bridge.hpp"
#include "ui_hub.hpp"

namespace binpick::control::internal {
namespace {

std::vector<UiFrame> TakeAll(UiHub& hub, UiHub::ClientId id) {
  std::vector<UiFrame> frames;
  UiFrame f;
  while (hub.Take(id, &f)) {
    frames.push_back(f);
    hub.Sent(id);  // as the server does once the write is done
  }
  return frames;
}

TEST(UiHub, APageThatConnectsLaterGetsTheLatestOfEveryTopicInTheOrderTheyFirstCame) {
  UiHub hub;
  hub.Publish("cell", R"({"name":"a"})");
  hub.Publish("state", R"({"state":"home"})");
  hub.Publish("cell", R"({"name":"b"})");
  hub.Publish("cloud", std::string("BPC1\0\0\0\0", 8), true);
  int wakes = 0;
  const UiHub::ClientId id = hub.Join([&] { ++wakes; });
  EXPECT_EQ(wakes, 1);
  const std::vector<UiFrame> frames = TakeAll(hub, id);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].topic, "cell");
  EXPECT_EQ(*frames[0].data, R"({"topic":"cell","data":{"name":"b"}})");
  EXPECT_EQ(frames[1].topic, "state");
  EXPECT_TRUE(frames[2].binary);
  EXPECT_EQ(frames[2].data->substr(0, 4), "BPC1");  // binary frames go as they are
  // The snapshot: JSON topics only, each its latest.
  const nlohmann::json snap = nlohmann::json::parse(hub.SnapshotJson());
  EXPECT_EQ(snap["cell"]["name"], "b");
  EXPECT_EQ(snap["state"]["state"], "home");
  EXPECT_FALSE(snap.contains("cloud"));
}

TEST(UiHub, AClientThatDoesNotTakeItsMessagesHoldsOneATopicAndTheNewest) {
  UiHub hub;
  const UiHub::ClientId slow = hub.Join({});
  const UiHub::ClientId fast = hub.Join({});
  for (int i = 0; i < 10000; ++i) {
    hub.Publish("robot", "{\"i\":" + std::to_string(i) + "}");
    if (i % 100 == 0) hub.Publish("state", "{\"i\":" + std::to_string(i) + "}");
    UiFrame f;
    while (hub.Take(fast, &f)) hub.Sent(fast);
  }
  EXPECT_FALSE(hub.Drained());
  const std::vector<UiFrame> frames = TakeAll(hub, slow);
  ASSERT_EQ(frames.size(), 2u);  // one a topic, whatever was published
  EXPECT_EQ(*frames[0].payload, "{\"i\":9999}");
  EXPECT_EQ(*frames[1].payload, "{\"i\":9900}");
  EXPECT_TRUE(hub.Drained());
  const UiHub::Stats s = hub.GetStats();
  EXPECT_EQ(s.published, 10100u);
  EXPECT_EQ(s.clients, 2u);
  // Every message reached the fast client or was superseded for the slow one.
  EXPECT_EQ(s.delivered + s.superseded, 2 * s.published);
}

TEST(UiHub, DrainedOnlyOnceTheLastMessageTakenWasSent) {
  UiHub hub;
  const UiHub::ClientId id = hub.Join({});
  EXPECT_TRUE(hub.Drained());
  hub.Publish("report", "{}");
  EXPECT_FALSE(hub.Drained());
  UiFrame f;
  ASSERT_TRUE(hub.Take(id, &f));
  EXPECT_FALSE(hub.Drained());  // taken, still being written
  hub.Sent(id);
  EXPECT_TRUE(hub.Drained());
}

TEST(UiHub, TextThatIsNotUtf8IsReplacedNotThrownOver) {
  const std::string json = DumpJson(nlohmann::json{{"error", std::string("no such file: /x\xff")}});
  EXPECT_NE(json.find("/x"), std::string::npos);
  nlohmann::json back;
  EXPECT_NO_THROW(back = nlohmann::json::parse(json));
  EXPECT_TRUE(back.contains("error"));
}

TEST(UiHub, AnAnswerGoesToItsClientOnlyAndIsNotKept) {
  UiHub hub;
  const UiHub::ClientId a = hub.Join({});
  const UiHub::ClientId b = hub.Join({});
  hub.SendTo(a, "ack", R"({"ok":true})");
  EXPECT_EQ(TakeAll(hub, a).size(), 1u);
  EXPECT_TRUE(TakeAll(hub, b).empty());
  EXPECT_EQ(hub.Latest("ack"), "");
  hub.Leave(a);
  hub.SendTo(a, "ack", "{}");  // a client gone: nothing, no error
  EXPECT_EQ(hub.GetStats().clients, 1u);
}

TEST(UiAccess, OnlyTheDefaultLoopbackAddressGoesWithoutAToken) {
  EXPECT_FALSE(MakeUiAccess("127.0.0.1", "").Required());
  const UiAccess other = MakeUiAccess("127.0.0.2", "");
  ASSERT_TRUE(other.Required());
  EXPECT_TRUE(other.generated);
  EXPECT_EQ(other.token.size(), 32u);
  EXPECT_EQ(other.token.find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_NE(NewUiToken(), NewUiToken());
  const UiAccess given = MakeUiAccess("0.0.0.0", "abcdefghijklmnop");
  EXPECT_EQ(given.token, "abcdefghijklmnop");
  EXPECT_FALSE(given.generated);
  EXPECT_TRUE(MakeUiAccess("127.0.0.1", "abcdefghijklmnop").Required());  // given: asked for
  EXPECT_THROW(MakeUiAccess("127.0.0.1", "short"), Error);
  EXPECT_THROW(MakeUiAccess("127.0.0.1", "has a space in it!"), Error);
  EXPECT_THROW(MakeUiAccess("127.0.0.1", "abcdefghijklmnop&x"), Error);
}

TEST(UiAccess, TheTokenIsFoundInTheHeaderTheQueryOrTheCookieAndComparedWhole) {
  EXPECT_EQ(OfferedToken("/", "Bearer abc", ""), "abc");
  EXPECT_EQ(OfferedToken("/ws?x=1&token=t0k3n#frag", "", ""), "t0k3n");
  EXPECT_EQ(OfferedToken("/app.js", "", "a=1; binpick_token=c00kie"), "c00kie");
  EXPECT_EQ(OfferedToken("/?tokenx=1", "Basic abc", "binpick_tokens=2"), "");
  EXPECT_TRUE(SameToken("abcdefghijklmnop", "abcdefghijklmnop"));
  EXPECT_FALSE(SameToken("abcdefghijklmnop", "abcdefghijklmnoq"));
  EXPECT_FALSE(SameToken("abcdefghijklmnop", "abcdefghijklmno"));
  EXPECT_FALSE(SameToken("abcdefghijklmnop", "abcdefghijklmnopq"));
  EXPECT_FALSE(SameToken("", ""));  // no token is never a match
}

TEST(UiEndpoint, AnAddressAndAPortOrAPortAlone) {
  UiEndpoint e = ParseUiEndpoint("8080");
  EXPECT_EQ(e.address, "127.0.0.1");
  EXPECT_EQ(e.port, 8080);
  e = ParseUiEndpoint("127.0.0.2:0");
  EXPECT_EQ(e.address, "127.0.0.2");
  EXPECT_EQ(e.port, 0);
  for (const char* bad : {"localhost:80", "1.2.3:80", ":80", "127.0.0.1:", "127.0.0.1:65536",
                          "127.0.0.1:-1", "127.0.0.1:80x", "eighty"}) {
    try {
      ParseUiEndpoint(bad);
      ADD_FAILURE() << bad << " was taken";
    } catch (const Error& err) {
      EXPECT_NE(std::string(err.what()).find(bad), std::string::npos) << err.what();
    }
  }
}

TEST(UiServerPaths, OnlyPlainPathsInsideTheServedFolder) {
  EXPECT_EQ(SafeTargetPath("/app.js?v=2"), "/app.js");
  EXPECT_EQ(SafeTargetPath("/"), "/");
  EXPECT_EQ(SafeTargetPath("/api/output/first_image.png#x"), "/api/output/first_image.png");
  for (const char* bad :
       {"", "app.js", "/../etc/passwd", "/a/..", "/%2e%2e/x", "/a\\b", "http://host/"})
    EXPECT_EQ(SafeTargetPath(bad), "") << bad;
}

TEST(UiCloud, ThinnedToTheHighestPointOfEachCellUnderTheLimit) {
  // A 100 x 60 mm floor sampled every 0.1 mm (600,000 points) and one pellet top 14 mm above.
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 1000; ++i)
    for (int j = 0; j < 600; ++j)
      points.emplace_back(0.5f + static_cast<float>(i) * 1e-4f, static_cast<float>(j) * 1e-4f,
                          0.1f);
  points.emplace_back(0.55f, 0.03f, 0.114f);
  points.emplace_back(std::nanf(""), 0.f, 0.f);  // not a point: left out
  double cell_m = 0;
  const std::vector<Eigen::Vector3f> shown = DecimateCloud(points, 5000, &cell_m);
  EXPECT_LE(shown.size(), 5000u);
  EXPECT_GT(shown.size(), 2000u);  // not thinned more than it needs
  // 6000 mm^2 in at most 5000 cells: cells of at least 1.1 mm.
  EXPECT_GE(cell_m, 0.0011);
  float top = 0;
  for (const Eigen::Vector3f& p : shown) {
    ASSERT_TRUE(p.allFinite());
    top = std::max(top, p.z());
  }
  EXPECT_FLOAT_EQ(top, 0.114f);  // the highest point of its cell is kept
  // Small clouds pass whole, at 1 mm.
  const std::vector<Eigen::Vector3f> few = {{0, 0, 0}, {0.01f, 0, 0}};
  EXPECT_EQ(DecimateCloud(few, 5000, &cell_m).size(), 2u);
  EXPECT_DOUBLE_EQ(cell_m, 0.001);
  EXPECT_TRUE(DecimateCloud({}, 5000, &cell_m).empty());
}

TEST(UiCloud, TheBinaryFrameIsItsMagicItsCountAndMillimetres) {
  const std::string f = CloudFrame({{0.001f, -0.002f, 0.5f}});
  ASSERT_EQ(f.size(), 8u + 12u);
  EXPECT_EQ(f.substr(0, 4), "BPC1");
  std::uint32_t n = 0;
  std::memcpy(&n, f.data() + 4, 4);
  EXPECT_EQ(n, 1u);
  float mm[3];
  std::memcpy(mm, f.data() + 8, 12);
  EXPECT_FLOAT_EQ(mm[0], 1.f);
  EXPECT_FLOAT_EQ(mm[1], -2.f);
  EXPECT_FLOAT_EQ(mm[2], 500.f);
}

TEST(UiCloud, Base64AsRfc4648Says) {
  EXPECT_EQ(Base64(""), "");
  EXPECT_EQ(Base64("f"), "Zg==");
  EXPECT_EQ(Base64("fo"), "Zm8=");
  EXPECT_EQ(Base64("foo"), "Zm9v");
  EXPECT_EQ(Base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64(std::string("\xff\x00\x10", 3)), "/wAQ");
}

}  // namespace
}  // namespace binpick::control::internal
